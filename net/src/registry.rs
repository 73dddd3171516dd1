//! The learner's table of registered actors: ids, layouts, liveness, chunk sequence numbers.
//! A building block for a `Learner` implementation (the learner process owns the policy).

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use wbc_proto::v1::{ActorInfo, Capabilities};

use crate::assemble::ChunkMeta;
use crate::validate::{Layout, VersionWindow};
use crate::Refusal;

/// One registered actor.
#[derive(Debug, Clone)]
pub struct ActorRecord {
    pub actor_id: u64,
    pub name: String,
    pub layout: Layout,
    pub capabilities: Capabilities,
    pub registered: SystemTime,
    pub last_seen: SystemTime,
    last_seen_mono: Instant,
    /// Highest accepted chunk sequence number.
    pub last_chunk_seq: Option<u64>,
    pub chunks_accepted: u64,
    pub chunks_refused: u64,
    /// The latest heartbeat's statistics.
    pub stats: BTreeMap<String, f64>,
}

#[derive(Debug)]
struct Inner {
    next_id: u64,
    actors: HashMap<u64, ActorRecord>,
}

/// Registered actors, behind one mutex (every operation is short).
#[derive(Debug)]
pub struct ActorRegistry {
    inner: Mutex<Inner>,
}

impl Default for ActorRegistry {
    fn default() -> Self {
        Self::new()
    }
}

impl ActorRegistry {
    /// Ids start at 1 (0 never names an actor).
    pub fn new() -> Self {
        Self::starting_at(1)
    }

    /// Ids start at `first` (e.g. derived from the run's start time so that ids of a restarted
    /// learner do not collide with those of the previous one).
    pub fn starting_at(first: u64) -> Self {
        ActorRegistry {
            inner: Mutex::new(Inner {
                next_id: first.max(1),
                actors: HashMap::new(),
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Registers an actor and returns its new id.
    pub fn register(&self, name: &str, layout: Layout, capabilities: Capabilities) -> u64 {
        let mut g = self.lock();
        let id = g.next_id;
        g.next_id += 1;
        let now = SystemTime::now();
        g.actors.insert(
            id,
            ActorRecord {
                actor_id: id,
                name: name.to_string(),
                layout,
                capabilities,
                registered: now,
                last_seen: now,
                last_seen_mono: Instant::now(),
                last_chunk_seq: None,
                chunks_accepted: 0,
                chunks_refused: 0,
                stats: BTreeMap::new(),
            },
        );
        id
    }

    fn with<R>(&self, id: u64, f: impl FnOnce(&mut ActorRecord) -> R) -> Result<R, Refusal> {
        let mut g = self.lock();
        let a = g.actors.get_mut(&id).ok_or(Refusal::UnknownActor(id))?;
        a.last_seen = SystemTime::now();
        a.last_seen_mono = Instant::now();
        Ok(f(a))
    }

    /// Marks the actor as seen; fails for an unknown id.
    pub fn touch(&self, id: u64) -> Result<(), Refusal> {
        self.with(id, |_| ())
    }

    pub fn get(&self, id: u64) -> Option<ActorRecord> {
        self.lock().actors.get(&id).cloned()
    }

    pub fn layout(&self, id: u64) -> Result<Layout, Refusal> {
        self.with(id, |a| a.layout)
    }

    /// Records a heartbeat's statistics (validate them first).
    pub fn heartbeat(&self, id: u64, stats: BTreeMap<String, f64>) -> Result<(), Refusal> {
        self.with(id, |a| a.stats = stats)
    }

    /// Admission of a chunk from its first part: a known actor, a policy version inside
    /// `window`, a sequence number above the last accepted one. Returns the actor's layout.
    /// Counts nothing: call [`ActorRegistry::refuse_chunk`] for refusals.
    pub fn admit_chunk(&self, meta: &ChunkMeta, window: VersionWindow) -> Result<Layout, Refusal> {
        self.with(meta.actor_id, |a| {
            if let Some(last) = a.last_chunk_seq.filter(|&l| meta.chunk_seq <= l) {
                return Err(Refusal::DuplicateChunk {
                    actor_id: meta.actor_id,
                    chunk_seq: meta.chunk_seq,
                    last,
                });
            }
            window.check(meta.policy_version)?;
            Ok(a.layout)
        })?
    }

    /// Records an accepted chunk; refuses a sequence number that is not above the last accepted
    /// one (two concurrent pushes of the same chunk: only the first one counts; the refusal is not
    /// counted).
    pub fn accept_chunk(&self, id: u64, chunk_seq: u64) -> Result<(), Refusal> {
        self.with(id, |a| {
            if let Some(last) = a.last_chunk_seq.filter(|&l| chunk_seq <= l) {
                return Err(Refusal::DuplicateChunk {
                    actor_id: id,
                    chunk_seq,
                    last,
                });
            }
            a.last_chunk_seq = Some(chunk_seq);
            a.chunks_accepted += 1;
            Ok(())
        })?
    }

    /// Counts a refused chunk for the actor (no-op for unknown ids).
    pub fn refuse_chunk(&self, id: u64) {
        if let Some(a) = self.lock().actors.get_mut(&id) {
            a.chunks_refused += 1;
        }
    }

    pub fn remove(&self, id: u64) -> Option<ActorRecord> {
        self.lock().actors.remove(&id)
    }

    /// Removes actors not seen for `timeout`; returns them.
    pub fn expire(&self, timeout: Duration) -> Vec<ActorRecord> {
        let mut g = self.lock();
        let now = Instant::now();
        let dead: Vec<u64> = g
            .actors
            .values()
            .filter(|a| now.duration_since(a.last_seen_mono) > timeout)
            .map(|a| a.actor_id)
            .collect();
        dead.iter().filter_map(|id| g.actors.remove(id)).collect()
    }

    pub fn len(&self) -> usize {
        self.lock().actors.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total environments over all actors.
    pub fn total_envs(&self) -> usize {
        self.lock().actors.values().map(|a| a.layout.num_envs).sum()
    }

    /// `StatusReply.actors`, by id.
    pub fn actor_infos(&self) -> Vec<ActorInfo> {
        let g = self.lock();
        let mut v: Vec<ActorInfo> = g
            .actors
            .values()
            .map(|a| ActorInfo {
                actor_id: a.actor_id,
                name: a.name.clone(),
                last_seen_unix_ms: a
                    .last_seen
                    .duration_since(UNIX_EPOCH)
                    .map_or(0, |d| d.as_millis() as u64),
                num_envs: a.layout.num_envs as u32,
                chunks_accepted: a.chunks_accepted,
                chunks_refused: a.chunks_refused,
                stats: a.stats.clone(),
            })
            .collect();
        v.sort_by_key(|a| a.actor_id);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifecycle() {
        let r = ActorRegistry::new();
        let layout = Layout {
            steps: 2,
            num_envs: 3,
            obs_dim: 4,
            critic_obs_dim: 5,
            action_dim: 1,
        };
        let a = r.register("a", layout, Capabilities::default());
        let b = r.register("b", layout, Capabilities::default());
        assert_eq!((a, b), (1, 2));
        assert_eq!(r.layout(a).unwrap(), layout);
        assert_eq!(r.layout(99).unwrap_err().reason(), "unknown_actor");
        let w = VersionWindow {
            current: 5,
            max_lag: 1,
        };
        let meta = ChunkMeta {
            actor_id: a,
            chunk_seq: 0,
            policy_version: 5,
            num_parts: 1,
        };
        r.admit_chunk(&meta, w).unwrap();
        r.accept_chunk(a, 0).unwrap();
        assert_eq!(
            r.admit_chunk(&meta, w).unwrap_err().reason(),
            "duplicate_chunk"
        );
        assert_eq!(
            r.accept_chunk(a, 0).unwrap_err().reason(),
            "duplicate_chunk"
        );
        let meta = ChunkMeta {
            chunk_seq: 1,
            policy_version: 3,
            ..meta
        };
        assert_eq!(
            r.admit_chunk(&meta, w).unwrap_err().reason(),
            "policy_too_old"
        );
        r.refuse_chunk(a);
        let infos = r.actor_infos();
        assert_eq!(infos.len(), 2);
        assert_eq!((infos[0].chunks_accepted, infos[0].chunks_refused), (1, 1));
        assert_eq!(r.total_envs(), 6);
        assert!(r.expire(Duration::from_secs(3600)).is_empty());
        assert_eq!(r.expire(Duration::ZERO).len(), 2);
        assert!(r.is_empty());
    }
}

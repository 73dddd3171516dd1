//! Policy weights on the wire, and the server's broadcast of versions.
//!
//! The broadcast is a `tokio::sync::watch` channel holding the newest `PolicyUpdate`: each
//! subscriber's stream yields the newest version newer than what it has when it subscribes, then
//! every later version at most once; a slow subscriber skips versions instead of queueing them.
//! Tensor data is `Bytes`, so handing the same update to many subscribers copies no weights.

use std::collections::BTreeSet;
use std::pin::Pin;
use std::sync::Arc;

use futures::Stream;
use tokio::sync::watch;
use tonic::Status;
use wbc_proto::v1::{DType, PolicyUpdate, Tensor};

use crate::tensor::{check_tensor, decode_f32, encode_f32};
use crate::validate::{check_name, Limits};
use crate::Refusal;

/// One named `f32` tensor of a policy.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// Builds a `PolicyUpdate` (one copy of each tensor into little-endian bytes).
pub fn encode_policy<'a>(
    version: u64,
    weights: impl IntoIterator<Item = (&'a str, &'a [usize], &'a [f32])>,
    meta: impl Into<String>,
) -> PolicyUpdate {
    PolicyUpdate {
        version,
        weights: weights
            .into_iter()
            .map(|(n, s, d)| encode_f32(n, s, d))
            .collect(),
        meta: meta.into(),
    }
}

/// Checks a `PolicyUpdate` without decoding: version ≥ 1, tensor count, unique valid names, f32,
/// rank ≤ `max_rank`, data lengths, total bytes ≤ `max_policy_bytes`. Returns the total bytes.
pub fn check_policy(update: &PolicyUpdate, limits: &Limits) -> Result<u64, Refusal> {
    if update.version == 0 {
        return Err(Refusal::InvalidValue {
            what: "policy version".into(),
            detail: "0 is reserved for \"none\"".into(),
        });
    }
    if update.weights.len() > limits.max_policy_tensors {
        return Err(Refusal::TooLarge {
            what: "policy tensors".into(),
            size: update.weights.len() as u64,
            limit: limits.max_policy_tensors as u64,
        });
    }
    let mut names = BTreeSet::new();
    let mut total = 0u64;
    for t in &update.weights {
        check_name("policy tensor name", &t.name, limits.max_name_len)?;
        if !names.insert(t.name.as_str()) {
            return Err(Refusal::Malformed(format!(
                "policy tensor {} appears twice",
                t.name
            )));
        }
        if t.shape.len() > limits.max_rank {
            return Err(Refusal::Shape {
                what: t.name.clone(),
                got: t.shape.clone(),
                expected: format!("rank ≤ {}", limits.max_rank),
            });
        }
        check_tensor(t, DType::DtypeF32, limits.max_policy_bytes / 4)?;
        total += t.data.len() as u64;
        if total > limits.max_policy_bytes {
            return Err(Refusal::TooLarge {
                what: "policy".into(),
                size: total,
                limit: limits.max_policy_bytes,
            });
        }
    }
    Ok(total)
}

/// Validates and decodes a `PolicyUpdate` (see [`check_policy`]; every value must be finite).
pub fn decode_policy(update: &PolicyUpdate, limits: &Limits) -> Result<Vec<NamedTensor>, Refusal> {
    check_policy(update, limits)?;
    update
        .weights
        .iter()
        .map(|t: &Tensor| {
            let (shape, data) = decode_f32(t, limits.max_policy_bytes / 4)?;
            Ok(NamedTensor {
                name: t.name.clone(),
                shape,
                data,
            })
        })
        .collect()
}

/// The server's policy broadcast.
#[derive(Debug, Clone)]
pub struct PolicyBroadcast {
    tx: Arc<watch::Sender<Option<Arc<PolicyUpdate>>>>,
}

impl Default for PolicyBroadcast {
    fn default() -> Self {
        Self::new()
    }
}

/// A stream of policy updates for one subscriber.
pub type PolicyStream = Pin<Box<dyn Stream<Item = Result<PolicyUpdate, Status>> + Send + 'static>>;

impl PolicyBroadcast {
    /// No policy yet (version 0).
    pub fn new() -> Self {
        PolicyBroadcast {
            tx: Arc::new(watch::channel(None).0),
        }
    }

    /// Publishes a new version; it must be newer than the current one.
    pub fn publish(&self, update: PolicyUpdate) -> Result<(), Refusal> {
        let current = self.version();
        if update.version <= current {
            return Err(Refusal::InvalidValue {
                what: "policy version".into(),
                detail: format!("{} is not newer than {current}", update.version),
            });
        }
        self.tx.send_replace(Some(Arc::new(update)));
        Ok(())
    }

    /// The current version (0 before the first publish).
    pub fn version(&self) -> u64 {
        self.tx.borrow().as_ref().map_or(0, |u| u.version)
    }

    pub fn latest(&self) -> Option<Arc<PolicyUpdate>> {
        self.tx.borrow().clone()
    }

    /// Number of live subscriber streams.
    pub fn subscribers(&self) -> usize {
        self.tx.receiver_count()
    }

    /// A stream of the versions newer than `have_version`: first the newest one (if newer), then
    /// each later one at most once. Ends when the broadcast is dropped.
    pub fn subscribe(&self, have_version: u64) -> PolicyStream {
        let rx = self.tx.subscribe();
        Box::pin(futures::stream::unfold(
            (rx, have_version),
            |(mut rx, mut last)| async move {
                loop {
                    let newest = rx.borrow_and_update().clone();
                    if let Some(u) = newest {
                        if u.version > last {
                            last = u.version;
                            // Cloning copies names and shapes; tensor data is shared `Bytes`.
                            return Some((Ok(PolicyUpdate::clone(&u)), (rx, last)));
                        }
                    }
                    if rx.changed().await.is_err() {
                        return None;
                    }
                }
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use futures::StreamExt;

    fn update(v: u64) -> PolicyUpdate {
        encode_policy(v, [("w", &[2usize][..], &[v as f32, 1.0][..])], "")
    }

    #[tokio::test]
    async fn newest_then_each_once() {
        let b = PolicyBroadcast::new();
        b.publish(update(1)).unwrap();
        b.publish(update(2)).unwrap();
        assert!(b.publish(update(2)).is_err());
        let mut s = b.subscribe(0);
        assert_eq!(s.next().await.unwrap().unwrap().version, 2);
        b.publish(update(3)).unwrap();
        assert_eq!(s.next().await.unwrap().unwrap().version, 3);
        // Already has 3: sees only 5, not 4.
        let mut s2 = b.subscribe(3);
        b.publish(update(4)).unwrap();
        b.publish(update(5)).unwrap();
        assert_eq!(s2.next().await.unwrap().unwrap().version, 5);
        assert_eq!(s.next().await.unwrap().unwrap().version, 5);
        drop(b);
        assert!(s.next().await.is_none());
    }

    #[test]
    fn decode_checks() {
        let l = Limits::default();
        let u = update(3);
        let w = decode_policy(&u, &l).unwrap();
        assert_eq!(
            w[0],
            NamedTensor {
                name: "w".into(),
                shape: vec![2],
                data: vec![3.0, 1.0]
            }
        );
        let mut bad = u.clone();
        bad.weights.push(bad.weights[0].clone());
        assert_eq!(decode_policy(&bad, &l).unwrap_err().reason(), "malformed");
        let bad = encode_policy(1, [("w", &[1usize][..], &[f32::NAN][..])], "");
        assert_eq!(decode_policy(&bad, &l).unwrap_err().reason(), "non_finite");
        let mut bad = u.clone();
        bad.weights[0].data = bad.weights[0].data.slice(..5);
        assert_eq!(decode_policy(&bad, &l).unwrap_err().reason(), "data_length");
        let small = Limits {
            max_policy_bytes: 4,
            ..Limits::default()
        };
        assert_eq!(decode_policy(&u, &small).unwrap_err().reason(), "too_large");
        let mut bad = u;
        bad.version = 0;
        assert_eq!(
            decode_policy(&bad, &l).unwrap_err().reason(),
            "invalid_value"
        );
    }
}

//! The fixed-base workspace: end-effector poses (in the base frame) the arm reaches without
//! colliding with itself or the body, with the legs at the default stance. Commands are drawn
//! from it: a bin (concentric cylinder about the base z axis) uniformly, then a pose in the bin,
//! so far-reaching poses are not drowned by the many near ones.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::parry::query;
use rapier3d::prelude::SharedShape;
use sha2::{Digest, Sha256};

use super::config::CommandConfig;
use crate::physics::convert::pose_to_glam;
use crate::physics::parry_shape;
use crate::robot::Robot;

/// A bounded collider used for the self-collision check.
struct CheckShape {
    body: usize,
    shape: SharedShape,
    /// Pose in the body frame.
    local: Isometry3<f64>,
    /// Bounding-sphere radius about `local`'s origin, for a cheap reject.
    radius: f64,
}

/// Self-collision checker for arm configurations at the default leg stance. Checks every pair
/// of colliders with at least one on the arm, except pairs on the same or adjacent bodies and
/// pairs that already overlap at the default pose.
pub struct CollisionChecker {
    shapes: Vec<CheckShape>,
    /// Index pairs into `shapes` to test (at least one on the arm, bodies not adjacent).
    pairs: Vec<(usize, usize)>,
}

impl CollisionChecker {
    pub fn new(robot: &Robot) -> Self {
        let model = &robot.model;
        let arm_bodies: Vec<usize> = robot
            .group("arm")
            .map(|i| model.joints[robot.joints[i].model_joint].child)
            .collect();
        let parent_of = |b: usize| model.bodies[b].parent_joint.map(|j| model.joints[j].parent);
        let adjacent =
            |a: usize, b: usize| a == b || parent_of(a) == Some(b) || parent_of(b) == Some(a);
        let mut shapes = Vec::new();
        for (bi, body) in model.bodies.iter().enumerate() {
            for c in &body.colliders {
                let (shape, local) = parry_shape(&c.shape, &c.pose);
                let radius = shape.compute_local_bounding_sphere().radius() as f64
                    + shape.compute_local_bounding_sphere().center().length() as f64;
                shapes.push(CheckShape {
                    body: bi,
                    shape,
                    local,
                    radius,
                });
            }
        }
        let mut pairs = Vec::new();
        for i in 0..shapes.len() {
            for j in i + 1..shapes.len() {
                let (a, b) = (shapes[i].body, shapes[j].body);
                let on_arm = arm_bodies.contains(&a) || arm_bodies.contains(&b);
                if on_arm && !adjacent(a, b) {
                    pairs.push((i, j));
                }
            }
        }
        // Like MoveIt's setup assistant: pairs already touching at the default pose (e.g. a
        // link's collider that also covers the next, bodyless link) are design overlaps, not
        // collisions, and are never checked.
        let mut checker = Self { shapes, pairs };
        let q0 = robot.default_positions();
        let poses = model.forward_kinematics(&robot.to_model_order(&q0));
        let pairs = std::mem::take(&mut checker.pairs);
        checker.pairs = pairs
            .into_iter()
            .filter(|&(i, j)| !checker.pair_collides(i, j, &poses))
            .collect();
        checker
    }

    /// The colliding pairs as (body, body) indices, for diagnostics.
    pub fn colliding_pairs(&self, poses: &[Isometry3<f64>]) -> Vec<(usize, usize)> {
        self.pairs
            .iter()
            .filter(|&&(i, j)| self.pair_collides(i, j, poses))
            .map(|&(i, j)| (self.shapes[i].body, self.shapes[j].body))
            .collect()
    }

    fn pair_collides(&self, i: usize, j: usize, poses: &[Isometry3<f64>]) -> bool {
        let (a, b) = (&self.shapes[i], &self.shapes[j]);
        let (pa, pb) = (poses[a.body] * a.local, poses[b.body] * b.local);
        if (pa.translation.vector - pb.translation.vector).norm() > a.radius + b.radius {
            return false;
        }
        query::intersection_test(&pose_to_glam(&pa), &*a.shape, &pose_to_glam(&pb), &*b.shape)
            .map_or(true, |r| r.intersecting)
    }

    /// Whether the robot at body poses `poses` (base frame) has an arm collision.
    pub fn collides(&self, poses: &[Isometry3<f64>]) -> bool {
        self.pairs
            .iter()
            .any(|&(i, j)| self.pair_collides(i, j, poses))
    }
}

/// The sampled workspace, binned by horizontal distance from the base z axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Workspace {
    /// Poses per bin, innermost first.
    pub bins: Vec<Vec<Isometry3<f64>>>,
    /// Outer radius of the outermost bin [m].
    pub max_radius: f64,
    /// Raw (unbalanced) occupancy of each bin among all valid samples.
    pub raw_fraction: Vec<f64>,
}

impl Workspace {
    /// Sweeps the arm joints uniformly over their ranges, keeps collision-free poses, and fills
    /// `workspace_bins` bins of `workspace_samples / bins` each (or what `workspace_max_tries`
    /// configurations yield).
    pub fn sample(robot: &Robot, config: &CommandConfig) -> Self {
        let model = &robot.model;
        let arm = robot.group("arm");
        let ee = robot
            .config
            .ee_link
            .as_ref()
            .and_then(|l| model.frame(l))
            .expect("the pose-tracking task needs an ee_link");
        let checker = CollisionChecker::new(robot);
        let mut rng = ChaCha8Rng::seed_from_u64(config.workspace_seed);
        let mut q = robot.default_positions();
        let per_bin = config.workspace_samples / config.workspace_bins;
        let limits: Vec<(f64, f64)> = arm
            .clone()
            .map(|i| {
                let j = &model.joints[robot.joints[i].model_joint];
                if j.is_limited() {
                    (j.lower, j.upper)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                }
            })
            .collect();
        let draw = |rng: &mut ChaCha8Rng, q: &mut Vec<f64>| -> Option<Isometry3<f64>> {
            for (k, i) in arm.clone().enumerate() {
                q[i] = rng.random_range(limits[k].0..=limits[k].1);
            }
            let poses = model.forward_kinematics(&robot.to_model_order(q));
            (!checker.collides(&poses)).then(|| poses[ee.body] * ee.pose)
        };
        // A first sweep fixes the radius of the outer bin.
        let mut valid = Vec::new();
        let mut tries = 0;
        while valid.len() < per_bin.max(2000) && tries < config.workspace_max_tries {
            tries += 1;
            if let Some(p) = draw(&mut rng, &mut q) {
                valid.push(p);
            }
        }
        let radius = |p: &Isometry3<f64>| p.translation.vector.xy().norm();
        let max_radius = valid.iter().map(radius).fold(0.0, f64::max).max(1e-6);
        let nb = config.workspace_bins;
        let bin_of =
            |p: &Isometry3<f64>| ((radius(p) / max_radius * nb as f64) as usize).min(nb - 1);
        let mut counts = vec![0usize; nb];
        let mut bins = vec![Vec::new(); nb];
        let place =
            |p: Isometry3<f64>, bins: &mut Vec<Vec<Isometry3<f64>>>, counts: &mut Vec<usize>| {
                let b = bin_of(&p);
                counts[b] += 1;
                if bins[b].len() < per_bin {
                    bins[b].push(p);
                }
            };
        for p in valid {
            place(p, &mut bins, &mut counts);
        }
        while bins.iter().any(|b| b.len() < per_bin) && tries < config.workspace_max_tries {
            tries += 1;
            if let Some(p) = draw(&mut rng, &mut q) {
                place(p, &mut bins, &mut counts);
            }
        }
        let total: usize = counts.iter().sum();
        tracing::info!(
            tries,
            valid = total,
            kept = bins.iter().map(Vec::len).sum::<usize>(),
            "workspace sampled"
        );
        Self {
            bins,
            max_radius,
            raw_fraction: counts
                .iter()
                .map(|&c| c as f64 / total.max(1) as f64)
                .collect(),
        }
    }

    /// Loads the workspace from `cache_dir` if a file for this robot and these settings exists,
    /// else samples it and writes the file (atomically).
    pub fn load_or_sample(robot: &Robot, config: &CommandConfig, cache_dir: Option<&Path>) -> Self {
        let Some(dir) = cache_dir else {
            return Self::sample(robot, config);
        };
        let path = Self::cache_path(robot, config, dir);
        if let Ok(ws) = Self::read(&path) {
            return ws;
        }
        let ws = Self::sample(robot, config);
        if let Err(e) = ws.write(&path) {
            tracing::warn!(path = %path.display(), error = %e, "could not cache the workspace");
        }
        ws
    }

    /// Cache file name: a hash of everything the sweep depends on.
    pub fn cache_path(robot: &Robot, config: &CommandConfig, dir: &Path) -> PathBuf {
        let mut h = Sha256::new();
        h.update(format!("{:?}", robot.model).as_bytes());
        h.update(format!("{:?}", robot.joints).as_bytes());
        h.update(format!("{config:?}").as_bytes());
        let d = h.finalize();
        let hex: String = d[..8].iter().map(|b| format!("{b:02x}")).collect();
        dir.join(format!("workspace-{hex}.bin"))
    }

    /// Draws a pose: a non-empty bin uniformly, then a pose in it.
    pub fn draw<R: Rng>(&self, rng: &mut R) -> &Isometry3<f64> {
        let nonempty: Vec<&Vec<Isometry3<f64>>> =
            self.bins.iter().filter(|b| !b.is_empty()).collect();
        let bin = nonempty[rng.random_range(0..nonempty.len())];
        &bin[rng.random_range(0..bin.len())]
    }

    pub fn len(&self) -> usize {
        self.bins.iter().map(Vec::len).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    const MAGIC: &'static [u8; 8] = b"WBCWS001";

    fn write(&self, path: &Path) -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut buf = Vec::new();
        buf.extend_from_slice(Self::MAGIC);
        buf.extend_from_slice(&self.max_radius.to_le_bytes());
        buf.extend_from_slice(&(self.bins.len() as u64).to_le_bytes());
        for (bin, frac) in self.bins.iter().zip(&self.raw_fraction) {
            buf.extend_from_slice(&frac.to_le_bytes());
            buf.extend_from_slice(&(bin.len() as u64).to_le_bytes());
            for p in bin {
                let q = p.rotation.quaternion();
                for v in [
                    p.translation.x,
                    p.translation.y,
                    p.translation.z,
                    q.w,
                    q.i,
                    q.j,
                    q.k,
                ] {
                    buf.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        // A unique temporary name: several actor processes may sample the same workspace at once.
        let tmp = path.with_extension(
            format!(
                "tmp.{}.{:?}",
                std::process::id(),
                std::thread::current().id()
            )
            .replace(['(', ')'], ""),
        );
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&buf)?;
        f.sync_all()?;
        std::fs::rename(tmp, path)
    }

    fn read(path: &Path) -> std::io::Result<Self> {
        let mut data = Vec::new();
        std::fs::File::open(path)?.read_to_end(&mut data)?;
        let bad =
            || std::io::Error::new(std::io::ErrorKind::InvalidData, "corrupt workspace cache");
        let mut at = 0usize;
        let mut take = |n: usize| -> std::io::Result<&[u8]> {
            let s = data.get(at..at + n).ok_or_else(bad)?;
            at += n;
            Ok(s)
        };
        if take(8)? != Self::MAGIC {
            return Err(bad());
        }
        let f64_at = |s: &[u8]| f64::from_le_bytes(s.try_into().expect("8 bytes"));
        let max_radius = f64_at(take(8)?);
        let nb = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes")) as usize;
        if nb > 1000 {
            return Err(bad());
        }
        let (mut bins, mut raw_fraction) = (Vec::new(), Vec::new());
        for _ in 0..nb {
            raw_fraction.push(f64_at(take(8)?));
            let n = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes")) as usize;
            let mut bin = Vec::with_capacity(n.min(1 << 20));
            for _ in 0..n {
                let v: Vec<f64> = (0..7)
                    .map(|_| take(8).map(f64_at))
                    .collect::<Result<_, _>>()?;
                let norm = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
                if v.iter().any(|x| !x.is_finite()) || (norm - 1.0).abs() > 1e-6 {
                    return Err(bad());
                }
                bin.push(Isometry3::from_parts(
                    Translation3::from(Vector3::new(v[0], v[1], v[2])),
                    UnitQuaternion::new_unchecked(Quaternion::new(v[3], v[4], v[5], v[6])),
                ));
            }
            bins.push(bin);
        }
        Ok(Self {
            bins,
            max_radius,
            raw_fraction,
        })
    }
}

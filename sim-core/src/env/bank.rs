//! Initial states. The paper starts episodes from states recorded while a locomotion policy
//! walked the terrain; we have no such policy, so the stand-in drops the robot in its default
//! stance at random spots of each tile, lets the PD controllers hold it, and keeps the states
//! that came to rest upright with all feet on the ground.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::physics::{flat_tile, PhysicsConfig, RobotSim};
use crate::robot::Robot;
use crate::terrain::Terrain;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BankConfig {
    /// Drops tried per tile.
    pub drops_per_tile: usize,
    /// How far from the tile centre a drop may land [m].
    pub spread: f64,
    /// Settling time before a state is recorded [s].
    pub settle_time: f64,
    /// Largest tilt of a kept state [deg] (the paper's 55°).
    pub max_tilt_deg: f64,
    /// Foot force that counts as contact [N].
    pub contact_force: f64,
    pub seed: u64,
}

impl Default for BankConfig {
    fn default() -> Self {
        Self {
            drops_per_tile: 4,
            spread: 1.5,
            settle_time: 1.0,
            max_tilt_deg: 55.0,
            contact_force: 1.0,
            seed: 0,
        }
    }
}

/// A stable state on one tile: base pose in the tile-local frame and joint positions.
#[derive(Clone, Debug)]
pub struct InitialState {
    pub base_pose: Isometry3<f64>,
    pub q: Vec<f64>,
}

/// Stable states per tile (indexed like `Terrain::tiles`).
#[derive(Clone, Debug)]
pub struct InitialStateBank {
    per_tile: Vec<Vec<InitialState>>,
    /// Drops tried and kept, for the log.
    pub tried: usize,
    pub kept: usize,
}

/// The joints of the robot standing on flat ground after `seconds` with its PD controllers
/// holding the default stance: the stance as gravity leaves it. The knees carry the trunk and
/// arm through kp-80 joints, so the trunk stands about 5 cm below the default stance's
/// kinematics, and a plan made from the default stance would ask it to rise that much.
pub fn standing_posture(robot: &Robot, physics: &PhysicsConfig, seconds: f64) -> Vec<f64> {
    let pose = Isometry3::translation(0.0, 0.0, robot.config.init_height);
    let mut sim = RobotSim::new(robot, &flat_tile(4.0), physics.clone(), pose);
    let steps = (seconds / (physics.dt * physics.decimation as f64)).ceil() as usize;
    for _ in 0..steps {
        sim.step();
    }
    sim.state().q.clone()
}

impl InitialStateBank {
    /// Builds the bank for the tiles in `tiles` (indices into `terrain.tiles()`), in parallel.
    /// A tile where every drop fell over keeps the default pose on its centre platform, so a
    /// reset always has somewhere to go.
    pub fn build(
        robot: &Robot,
        terrain: &Terrain,
        tiles: &[usize],
        physics: &PhysicsConfig,
        config: &BankConfig,
    ) -> Self {
        let control_dt = physics.dt * physics.decimation as f64;
        let settle_steps = (config.settle_time / control_dt).ceil() as usize;
        let all = terrain.tiles();
        let mut per_tile = vec![Vec::new(); all.len()];
        let results: Vec<(usize, Vec<InitialState>, usize)> = tiles
            .par_iter()
            .map(|&ti| {
                let tile = &all[ti];
                let mut rng = ChaCha8Rng::seed_from_u64(
                    config.seed ^ (ti as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                );
                let mut kept = Vec::new();
                let mut sim: Option<RobotSim> = None;
                for _ in 0..config.drops_per_tile {
                    let (x, y) = (
                        rng.random_range(-config.spread..=config.spread),
                        rng.random_range(-config.spread..=config.spread),
                    );
                    let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                    let ground = tile_height_max(terrain, tile.center, x, y);
                    let pose = Isometry3::from_parts(
                        Translation3::new(x, y, ground + robot.config.init_height),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                    );
                    let q0 = robot.default_positions();
                    let sim = match &mut sim {
                        Some(s) => {
                            s.reset(&pose, &q0, &vec![0.0; q0.len()]);
                            s
                        }
                        None => {
                            sim.insert(RobotSim::new(robot, &tile.geometry, physics.clone(), pose))
                        }
                    };
                    let mut failed = false;
                    for _ in 0..settle_steps {
                        failed |= sim.step().failed;
                    }
                    let s = sim.state();
                    let stable = !failed
                        && s.tilt().to_degrees() < config.max_tilt_deg
                        && s.feet_in_contact(config.contact_force) == robot.feet.len()
                        && !s.knee_contact
                        && !s.base_contact;
                    if stable {
                        kept.push(InitialState {
                            base_pose: Isometry3::from_parts(
                                Translation3::from(s.base_pos),
                                s.base_rot,
                            ),
                            q: s.q.clone(),
                        });
                    }
                }
                let n = kept.len();
                if kept.is_empty() {
                    let o = tile.origin;
                    kept.push(InitialState {
                        base_pose: Isometry3::translation(
                            0.0,
                            0.0,
                            (o[2] as f64) + robot.config.init_height,
                        ),
                        q: robot.default_positions(),
                    });
                }
                (ti, kept, n)
            })
            .collect();
        let (mut tried, mut kept_total) = (0, 0);
        for (ti, kept, n) in results {
            tried += config.drops_per_tile;
            kept_total += n;
            per_tile[ti] = kept;
        }
        tracing::info!(
            tried,
            kept = kept_total,
            tiles = tiles.len(),
            "initial-state bank built"
        );
        Self {
            per_tile,
            tried,
            kept: kept_total,
        }
    }

    /// The states recorded on a tile (never empty for a tile the bank was built for).
    pub fn states(&self, tile: usize) -> &[InitialState] {
        &self.per_tile[tile]
    }

    pub fn sample<R: Rng>(&self, tile: usize, rng: &mut R) -> &InitialState {
        let s = &self.per_tile[tile];
        assert!(
            !s.is_empty(),
            "initial-state bank was not built for tile {tile}"
        );
        &s[rng.random_range(0..s.len())]
    }
}

/// Highest ground under the robot's footprint around tile-local (x, y), from the O(1) coarse
/// map, so a drop never starts with a foot inside a step.
fn tile_height_max(terrain: &Terrain, center: [f32; 2], x: f64, y: f64) -> f64 {
    let mut h = f32::MIN;
    for dx in [-0.5f64, 0.0, 0.5] {
        for dy in [-0.4f64, 0.0, 0.4] {
            h = h.max(
                terrain.max_height_near(center[0] + (x + dx) as f32, center[1] + (y + dy) as f32),
            );
        }
    }
    h as f64
}

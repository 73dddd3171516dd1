//! N environments stepped in parallel. Each owns its world and its RNG stream, so results do
//! not depend on how rayon schedules them: the same seeds give bitwise-identical trajectories
//! on 1 or 16 threads.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::bank::InitialStateBank;
use crate::physics::{PhysicsConfig, RobotSim, StepReport};
use crate::robot::Robot;
use crate::terrain::Terrain;

/// One env: its world, its tile and its random stream.
pub struct EnvSlot {
    pub sim: RobotSim,
    /// Index into `Terrain::tiles`.
    pub tile: usize,
    pub rng: ChaCha8Rng,
    /// Physics failures (NaN, explosion, leaving the world) this env recovered from.
    pub failures: u64,
}

pub struct EnvBatch {
    pub robot: Arc<Robot>,
    pub terrain: Arc<Terrain>,
    pub bank: Arc<InitialStateBank>,
    pub envs: Vec<EnvSlot>,
}

impl EnvBatch {
    /// Creates one env per entry of `tiles`, each reset from the bank. Env `i` gets the RNG
    /// stream `i` of `seed`.
    pub fn new(
        robot: Arc<Robot>,
        terrain: Arc<Terrain>,
        bank: Arc<InitialStateBank>,
        tiles: &[usize],
        physics: &PhysicsConfig,
        seed: u64,
    ) -> Self {
        let envs = tiles
            .par_iter()
            .enumerate()
            .map(|(i, &tile)| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(i as u64);
                let s0 = bank.sample(tile, &mut rng).clone();
                let mut sim = RobotSim::new(
                    &robot,
                    &terrain.tiles()[tile].geometry,
                    physics.clone(),
                    s0.base_pose,
                );
                sim.reset(&s0.base_pose, &s0.q, &vec![0.0; s0.q.len()]);
                EnvSlot {
                    sim,
                    tile,
                    rng,
                    failures: 0,
                }
            })
            .collect();
        Self {
            robot,
            terrain,
            bank,
            envs,
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets env `i` to a random bank state of its tile.
    pub fn reset_env(&mut self, i: usize) {
        let bank = &self.bank;
        reset_slot(bank, &mut self.envs[i]);
    }

    /// Sets each env's joint targets (`targets` is `len() × num_joints`, policy order) and
    /// advances one control step. Envs whose physics failed are reset and counted; the
    /// returned reports say which.
    pub fn step(&mut self, targets: &[f64], reports: &mut [StepReport]) {
        let nj = self.robot.num_joints();
        assert_eq!(
            targets.len(),
            self.envs.len() * nj,
            "targets must be envs × joints"
        );
        assert_eq!(reports.len(), self.envs.len());
        let (bank, robot, terrain) = (&self.bank, &self.robot, &self.terrain);
        self.envs
            .par_iter_mut()
            .zip(targets.par_chunks(nj))
            .zip(reports.par_iter_mut())
            .for_each(|((env, t), report)| {
                env.sim.set_targets(t);
                *report = env.sim.step();
                if report.failed {
                    env.failures += 1;
                    tracing::debug!(tile = env.tile, "physics failure; env rebuilt");
                    // A non-finite state can poison rapier's caches (contacts, warm starts),
                    // so the world is rebuilt rather than teleported.
                    let geometry = &terrain.tiles()[env.tile].geometry;
                    env.sim =
                        RobotSim::new(robot, geometry, env.sim.config.clone(), Default::default());
                    reset_slot(bank, env);
                }
            });
    }
}

fn reset_slot(bank: &InitialStateBank, env: &mut EnvSlot) {
    let s = bank.sample(env.tile, &mut env.rng);
    let zeros = vec![0.0; s.q.len()];
    env.sim.reset(&s.base_pose, &s.q, &zeros);
}

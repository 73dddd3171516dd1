//! The robot on generated terrain: standing on rough and stair tiles, the initial-state bank,
//! and bitwise determinism of a parallel env batch across thread counts.

use std::path::Path;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use sim_core::env::{BankConfig, EnvBatch, InitialStateBank};
use sim_core::physics::{PhysicsConfig, RobotSim, StepReport};
use sim_core::robot::Robot;
use sim_core::terrain::{Terrain, TerrainConfig, TerrainKind};

fn alma() -> Arc<Robot> {
    Arc::new(
        Robot::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/robots/alma/robot.toml"
        )))
        .unwrap(),
    )
}

/// Two levels of flat, rough, stairs up and stairs down.
fn small_terrain() -> Arc<Terrain> {
    let kinds = [
        TerrainKind::Flat,
        TerrainKind::RandomRough,
        TerrainKind::StairsUp,
        TerrainKind::StairsDown,
    ];
    let config = TerrainConfig::one_column_per_kind(&kinds, 2);
    Arc::new(Terrain::generate(&config).unwrap())
}

fn tile_of(terrain: &Terrain, level: usize, kind: TerrainKind) -> usize {
    let col = (0..terrain.num_cols())
        .find(|&c| terrain.tile(level, c).kind == kind)
        .unwrap();
    terrain.tile_index(level, col)
}

fn stand_on(robot: &Robot, terrain: &Terrain, tile: usize) {
    let physics = PhysicsConfig::default();
    let bank = InitialStateBank::build(
        robot,
        terrain,
        &[tile],
        &physics,
        &BankConfig {
            drops_per_tile: 1,
            spread: 0.0,
            ..Default::default()
        },
    );
    assert_eq!(
        bank.kept, 1,
        "the drop on the tile centre must come to rest"
    );
    let s0 = &bank.states(tile)[0];
    let mut sim = RobotSim::new(
        robot,
        &terrain.tiles()[tile].geometry,
        physics.clone(),
        s0.base_pose,
    );
    sim.reset(&s0.base_pose, &s0.q, &vec![0.0; s0.q.len()]);
    let (z0, tilt0) = (sim.state().base_pos.z, sim.state().tilt());
    for i in 0..(10.0 / (physics.dt * physics.decimation as f64)) as usize {
        assert!(!sim.step().failed, "physics failure at step {i}");
        let s = sim.state();
        assert!(
            !s.knee_contact && !s.base_contact,
            "knee/base contact at step {i}"
        );
    }
    let s = sim.state();
    assert!(
        (s.base_pos.z - z0).abs() < 0.03,
        "height drift {:.3}",
        s.base_pos.z - z0
    );
    // Uneven ground may tilt the stance itself; standing means it stays where it settled.
    let dtilt = (s.tilt() - tilt0).abs().to_degrees();
    assert!(
        dtilt < 5.0,
        "tilt moved {dtilt:.1}° (from {:.1}°)",
        tilt0.to_degrees()
    );
    assert_eq!(s.feet_in_contact(1.0), 4);
}

#[test]
fn stands_on_rough_tile() {
    let (robot, terrain) = (alma(), small_terrain());
    stand_on(
        &robot,
        &terrain,
        tile_of(&terrain, 1, TerrainKind::RandomRough),
    );
}

#[test]
fn stands_on_stairs_tiles() {
    let (robot, terrain) = (alma(), small_terrain());
    stand_on(
        &robot,
        &terrain,
        tile_of(&terrain, 1, TerrainKind::StairsUp),
    );
    stand_on(
        &robot,
        &terrain,
        tile_of(&terrain, 1, TerrainKind::StairsDown),
    );
}

#[test]
fn bank_keeps_only_stable_states() {
    let (robot, terrain) = (alma(), small_terrain());
    let tiles: Vec<usize> = (0..terrain.tiles().len()).collect();
    let config = BankConfig {
        drops_per_tile: 2,
        ..Default::default()
    };
    let bank =
        InitialStateBank::build(&robot, &terrain, &tiles, &PhysicsConfig::default(), &config);
    assert_eq!(bank.tried, 2 * tiles.len());
    assert!(
        bank.kept >= tiles.len(),
        "most drops should stand: kept {} of {}",
        bank.kept,
        bank.tried
    );
    for &t in &tiles {
        for s in bank.states(t) {
            let up = s.base_pose.rotation * nalgebra::Vector3::z();
            assert!(
                up.z > 55f64.to_radians().cos(),
                "a kept state is tilted beyond 55°"
            );
        }
    }
}

fn run_batch(threads: usize) -> Vec<f64> {
    let (robot, terrain) = (alma(), small_terrain());
    let physics = PhysicsConfig::default();
    let tiles: Vec<usize> = (0..6).map(|i| i % terrain.tiles().len()).collect();
    let bank = Arc::new(InitialStateBank::build(
        &robot,
        &terrain,
        &tiles,
        &physics,
        &BankConfig {
            drops_per_tile: 2,
            ..Default::default()
        },
    ));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut batch = EnvBatch::new(robot.clone(), terrain, bank, &tiles, &physics, 7);
        let nj = robot.num_joints();
        let q0 = robot.default_positions();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut reports = vec![StepReport::default(); batch.len()];
        for _ in 0..50 {
            let targets: Vec<f64> = (0..batch.len() * nj)
                .map(|k| q0[k % nj] + rng.random_range(-0.3..0.3))
                .collect();
            batch.step(&targets, &mut reports);
        }
        batch
            .envs
            .iter()
            .flat_map(|e| {
                e.sim
                    .state()
                    .q
                    .iter()
                    .copied()
                    .chain(e.sim.state().base_pos.iter().copied())
            })
            .collect()
    })
}

#[test]
fn batch_is_bitwise_deterministic_across_thread_counts() {
    let one = run_batch(1);
    let two = run_batch(2);
    assert_eq!(one.len(), two.len());
    assert!(
        one.iter()
            .zip(&two)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "trajectories differ between 1 and 2 threads"
    );
}

#[test]
fn physics_failure_is_detected_counted_and_recovered() {
    let (robot, terrain) = (alma(), small_terrain());
    let physics = PhysicsConfig::default();
    let tiles = vec![0, 0];
    let bank = Arc::new(InitialStateBank::build(
        &robot,
        &terrain,
        &tiles[..1],
        &physics,
        &BankConfig {
            drops_per_tile: 1,
            spread: 0.0,
            ..Default::default()
        },
    ));
    let mut batch = EnvBatch::new(robot.clone(), terrain, bank, &tiles, &physics, 1);
    let nj = robot.num_joints();
    let mut targets: Vec<f64> = (0..2 * nj)
        .map(|k| robot.default_positions()[k % nj])
        .collect();
    targets[nj + 3] = f64::NAN; // poison env 1 only
    let mut reports = vec![StepReport::default(); 2];
    batch.step(&targets, &mut reports);
    assert!(!reports[0].failed && reports[1].failed, "{reports:?}");
    assert_eq!((batch.envs[0].failures, batch.envs[1].failures), (0, 1));
    assert!(
        batch.envs[1].sim.state().is_finite(),
        "the failed env must come back finite"
    );
    targets[nj + 3] = robot.default_positions()[3];
    for _ in 0..50 {
        batch.step(&targets, &mut reports);
        assert!(
            reports.iter().all(|r| !r.failed),
            "the rebuilt env keeps running"
        );
    }
}

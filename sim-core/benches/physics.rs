//! Physics throughput: full ALMA robot (18 joints), each terrain kind, standing and with the arm
//! moving, on 1 and 2 threads; and MuJoCo's ANYmal C (12 joints) measured in the same run as
//! the peer; and flat ground once more with upstream's semi-implicit and with always-explicit
//! velocity-product forces (`CoriolisMode`; the default, `Adaptive`, is explicit only on the
//! steps where the robot barely moves: each case prints the share of such steps); and the
//! heap allocations per physics step with the arm moving (a counting global allocator around
//! every case's timed loop: the step should allocate nothing in steady state). Prints one JSON object per
//! line.
//!
//! `cargo bench -p sim-core --bench physics` (add `-- --quick` for a shorter run).

use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Instant;

use sim_core::env::{BankConfig, EnvBatch, InitialStateBank};
use sim_core::physics::{CoriolisMode, PhysicsConfig, StepReport};

#[path = "../tests/support/counting_alloc.rs"]
mod counting_alloc;
use sim_core::robot::Robot;
use sim_core::terrain::{Terrain, TerrainConfig, TerrainKind};

const KINDS: [TerrainKind; 6] = [
    TerrainKind::Flat,
    TerrainKind::RandomRough,
    TerrainKind::Boxes,
    TerrainKind::StairsUp,
    TerrainKind::StairsDown,
    TerrainKind::SlopeUp,
];

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let control_steps = if quick { 100 } else { 400 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = Arc::new(Robot::load(&root.join("../assets/robots/alma/robot.toml")).unwrap());
    let config = TerrainConfig::one_column_per_kind(&KINDS, 2);
    let terrain = Arc::new(Terrain::generate(&config).unwrap());
    let physics = PhysicsConfig::default();
    let tiles: Vec<usize> = (0..terrain.num_cols())
        .map(|c| terrain.tile_index(1, c))
        .collect();
    let bank = Arc::new(InitialStateBank::build(
        &robot,
        &terrain,
        &tiles,
        &physics,
        &BankConfig {
            drops_per_tile: 1,
            spread: 0.0,
            ..Default::default()
        },
    ));

    let bench = Bench {
        robot: &robot,
        terrain: &terrain,
        bank: &bank,
        control_steps,
    };
    let mut rapier_flat_1t = None;
    let mut rapier_rough_1t = None;
    let mut flat_moving_allocations = None;
    for &tile in &tiles {
        let kind = terrain.tiles()[tile].kind;
        for arm_moving in [false, true] {
            for threads in [1usize, 2] {
                let envs = 2 * threads;
                let m = bench.measure(&physics, tile, threads, arm_moving);
                let physics_steps = (control_steps * physics.decimation * envs) as f64;
                let steps_per_s = physics_steps / (m.us * 1e-6);
                if threads == 1 && arm_moving && kind == TerrainKind::Flat {
                    flat_moving_allocations = Some(m.allocations as f64 / physics_steps);
                }
                let per_core = steps_per_s / threads as f64;
                if threads == 1 && !arm_moving {
                    match kind {
                        TerrainKind::Flat => rapier_flat_1t = Some(1e6 / per_core),
                        TerrainKind::RandomRough => rapier_rough_1t = Some(1e6 / per_core),
                        _ => {}
                    }
                }
                println!(
                    "{{\"bench\":\"rapier_alma\",\"terrain\":\"{}\",\"arm\":\"{}\",\"threads\":{threads},\"envs\":{envs},\"physics_steps_per_s\":{steps_per_s:.0},\"per_core\":{per_core:.0},\"us_per_step_per_core\":{:.1},\"explicit_coriolis_share\":{:.3}}}",
                    kind.name(),
                    if arm_moving { "moving" } else { "still" },
                    1e6 / per_core,
                    m.explicit_share
                );
            }
        }
    }

    // The same flat, one-thread cases with upstream's semi-implicit and with always-explicit
    // velocity-product forces, so what the default's switching buys is measured in the same run.
    if let Some(default_us) = rapier_flat_1t {
        let with = |coriolis| PhysicsConfig {
            coriolis,
            ..physics.clone()
        };
        for arm_moving in [false, true] {
            let us = |mode| {
                let c = with(mode);
                bench.measure(&c, tiles[0], 1, arm_moving).us
                    / (control_steps * c.decimation * 2) as f64
            };
            let default_us = if arm_moving {
                us(CoriolisMode::Adaptive)
            } else {
                default_us
            };
            let (semi_us, explicit_us) =
                (us(CoriolisMode::SemiImplicit), us(CoriolisMode::Explicit));
            println!(
                "{{\"bench\":\"coriolis\",\"terrain\":\"flat\",\"arm\":\"{}\",\"default_us\":{default_us:.1},\"semi_implicit_us\":{semi_us:.1},\"explicit_us\":{explicit_us:.1},\"semi_implicit_over_default\":{:.2}}}",
                if arm_moving { "moving" } else { "still" },
                semi_us / default_us
            );
        }
    }

    // Heap allocations in the flat, arm-moving, one-thread case's timed loop (the moving
    // robot's paths: rapier's energy guard runs once joints move).
    if let Some(per_step) = flat_moving_allocations {
        println!(
            "{{\"bench\":\"allocations\",\"terrain\":\"flat\",\"arm\":\"moving\",\"threads\":1,\"per_physics_step\":{per_step:.2}}}"
        );
    }

    match mujoco_peer(root, quick) {
        Ok(lines) => {
            for line in lines.lines() {
                println!("{line}");
                for (case, ours) in [("plane", rapier_flat_1t), ("hfield", rapier_rough_1t)] {
                    if line.contains(&format!("\"ground\":\"{case}\"")) {
                        if let (Some(ours), Some(theirs)) = (ours, field(line, "us_per_step")) {
                            println!(
                                "{{\"bench\":\"ratio\",\"ground\":\"{case}\",\"rapier_alma_us\":{ours:.1},\"mujoco_anymal_c_us\":{theirs:.1},\"rapier_over_mujoco\":{:.2}}}",
                                ours / theirs
                            );
                        }
                    }
                }
            }
        }
        Err(e) => println!("{{\"bench\":\"mujoco_anymal_c\",\"skipped\":{:?}}}", e),
    }
}

/// What the cases share: the robot, the terrain with one tile per kind, the initial states.
struct Bench<'a> {
    robot: &'a Arc<Robot>,
    terrain: &'a Arc<Terrain>,
    bank: &'a Arc<InitialStateBank>,
    control_steps: usize,
}

/// One case's timed loop: wall time and heap allocations.
struct Measured {
    us: f64,
    allocations: usize,
    /// Share of the timed physics steps with explicit velocity-product forces.
    explicit_share: f64,
}

impl Bench<'_> {
    /// `2 · threads` envs on `tile` stepped in a pool of `threads`.
    fn measure(
        &self,
        physics: &PhysicsConfig,
        tile: usize,
        threads: usize,
        arm_moving: bool,
    ) -> Measured {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut batch = EnvBatch::new(
                self.robot.clone(),
                self.terrain.clone(),
                self.bank.clone(),
                &vec![tile; 2 * threads],
                physics,
                1,
            );
            run(self.robot, &mut batch, self.control_steps, arm_moving)
        })
    }
}

/// Steps the batch; returns the timed loop's wall time and allocations.
fn run(robot: &Robot, batch: &mut EnvBatch, steps: usize, arm_moving: bool) -> Measured {
    let nj = robot.num_joints();
    let q0 = robot.default_positions();
    let arm = robot.group("arm");
    let mut targets: Vec<f64> = (0..batch.len() * nj).map(|k| q0[k % nj]).collect();
    let mut reports = vec![StepReport::default(); batch.len()];
    for _ in 0..20 {
        batch.step(&targets, &mut reports);
    }
    let coriolis = |batch: &EnvBatch| {
        batch.envs.iter().fold((0, 0), |(t, e), env| {
            let (ti, ei) = env.sim.coriolis_steps();
            (t + ti, e + ei)
        })
    };
    let (total0, explicit0) = coriolis(batch);
    let allocations = counting_alloc::allocations();
    let t = Instant::now();
    for s in 0..steps {
        if arm_moving {
            let phase = s as f64 * 0.02 * std::f64::consts::TAU * 0.5;
            for e in 0..batch.len() {
                for j in arm.clone() {
                    targets[e * nj + j] = q0[j] + 0.5 * (phase + j as f64).sin();
                }
            }
        }
        batch.step(&targets, &mut reports);
    }
    let us = t.elapsed().as_secs_f64() * 1e6;
    let allocations = counting_alloc::allocations() - allocations;
    let (total, explicit) = coriolis(batch);
    Measured {
        us,
        allocations,
        explicit_share: (explicit - explicit0) as f64 / (total - total0).max(1) as f64,
    }
}

fn field(line: &str, key: &str) -> Option<f64> {
    let rest = &line[line.find(&format!("\"{key}\":"))? + key.len() + 3..];
    rest.split([',', '}']).next()?.trim().parse().ok()
}

/// The MuJoCo release the reference figures were measured with.
const MUJOCO_VERSION: &str = "4.0.1";

/// Runs the MuJoCo peer script with the project's venv (installing mujoco `MUJOCO_VERSION` on
/// first use; another installed version is used as it is and named in the output).
fn mujoco_peer(root: &Path, quick: bool) -> Result<String, String> {
    let py = root.join("../.venv/bin/python");
    if !py.exists() {
        return Err("no .venv (run scripts/setup.sh)".into());
    }
    let has = Command::new(&py)
        .args(["-c", "import mujoco"])
        .status()
        .map_err(|e| e.to_string())?;
    if !has.success() {
        let ok = Command::new(&py)
            .args(["-m", "pip", "install", "--quiet"])
            .arg(format!("mujoco=={MUJOCO_VERSION}"))
            .status()
            .map_err(|e| e.to_string())?;
        if !ok.success() {
            return Err("pip install mujoco failed".into());
        }
    }
    let mut cmd = Command::new(&py);
    cmd.arg(root.join("benches/mujoco_anymal_c.py"))
        .arg(root.join("benches/mujoco"));
    if quick {
        cmd.arg("--quick");
    }
    let out = cmd.output().map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

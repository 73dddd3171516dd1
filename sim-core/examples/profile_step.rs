//! Steps one standing robot on flat ground for a while: a target for `perf record`.
//! `cargo run --release -p sim-core --example profile_step -- [control steps] [semi_implicit|explicit|adaptive]`
//! (the second argument picks `PhysicsConfig::coriolis`, for A/B runs of one binary).

use nalgebra::Isometry3;
use sim_core::physics::{flat_tile, CoriolisMode, PhysicsConfig, RobotSim};
use sim_core::robot::Robot;

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let robot = Robot::load(std::path::Path::new("assets/robots/alma/robot.toml")).unwrap();
    let coriolis = match std::env::args().nth(2).as_deref() {
        None | Some("semi_implicit") => CoriolisMode::SemiImplicit,
        Some("explicit") => CoriolisMode::Explicit,
        Some("adaptive") => CoriolisMode::Adaptive,
        Some(other) => {
            eprintln!(
                "unknown Coriolis mode {other:?}: expected explicit, adaptive or semi_implicit"
            );
            std::process::exit(2);
        }
    };
    let config = PhysicsConfig {
        coriolis,
        ..PhysicsConfig::default()
    };
    let mut sim = RobotSim::new(
        &robot,
        &flat_tile(8.0),
        config.clone(),
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    for _ in 0..100 {
        sim.step();
    }
    let t = std::time::Instant::now();
    for _ in 0..steps {
        sim.step();
    }
    let per = t.elapsed().as_secs_f64() / (steps * config.decimation) as f64;
    println!("{:.1} µs per physics step", per * 1e6);
}

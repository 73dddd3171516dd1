//! Drops the robot at its default stance on flat ground and prints how it settles.
//! `cargo run -p sim-core --example stand -- [robot.toml] [seconds]`

use nalgebra::Isometry3;
use sim_core::physics::{flat_tile, PhysicsConfig, RobotSim};
use sim_core::robot::Robot;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "assets/robots/alma/robot.toml".into());
    let seconds: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let robot = Robot::load(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
    let config = PhysicsConfig::default();
    let control_dt = config.dt * config.decimation as f64;
    let mut sim = RobotSim::new(
        &robot,
        &flat_tile(8.0),
        config,
        Isometry3::translation(0.0, 0.0, robot.config.init_height),
    );
    println!("mass {:.2} kg", robot.model.total_mass());
    let q0 = robot.to_model_order(&robot.default_positions());
    let poses = robot.model.forward_kinematics(&q0);
    for (&b, name) in robot.feet.iter().zip(&robot.config.feet) {
        let f = robot.model.frame(name).unwrap();
        println!(
            "{name} at default stance, base frame: {:?}",
            (poses[b] * f.pose).translation.vector.as_slice()
        );
    }
    for i in 0..(seconds / control_dt) as usize {
        let r = sim.step();
        let s = sim.state();
        if i % 5 == 0 || r.failed {
            println!(
                "t {:5.2} z {:.3} tilt {:5.2}° feet {:?} knee {} base {} other {} ee {:?} q0..3 {:?}",
                (i + 1) as f64 * control_dt,
                s.base_pos.z,
                s.tilt().to_degrees(),
                s.foot_force.iter().map(|f| *f as i32).collect::<Vec<_>>(),
                s.knee_contact as u8,
                s.base_contact as u8,
                s.other_contact as u8,
                s.ee_pose.translation.vector.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>(),
                &s.q[..3].iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>()
            );
        }
        if r.failed {
            break;
        }
    }
}

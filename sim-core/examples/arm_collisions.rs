//! Lists the arm self-collision pairs at the default pose (diagnostics for robot authors).
//! `cargo run -p sim-core --example arm_collisions -- [robot.toml]`

use sim_core::robot::Robot;
use sim_core::task::workspace::CollisionChecker;

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "assets/robots/alma/robot.toml".into());
    let robot = Robot::load(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"));
    let checker = CollisionChecker::new(&robot);
    let q = robot.default_positions();
    let poses = robot.model.forward_kinematics(&robot.to_model_order(&q));
    for (a, b) in checker.colliding_pairs(&poses) {
        println!(
            "{} <-> {}",
            robot.model.bodies[a].name, robot.model.bodies[b].name
        );
    }
}

//! Rapier physics for one robot in its own world: building the multibody from a [`Robot`],
//! the PD/DC-motor actuation, ground colliders, and the sensing the task reads.
//!
//! [`Robot`]: crate::robot::Robot

pub mod convert;
mod ground;
mod shape;
mod sim;
mod state;

pub use ground::flat_tile;
pub use shape::parry_shape;
pub use sim::{CoriolisMode, PhysicsConfig, RobotSim, StepReport, ADAPTIVE_EXPLICIT_BELOW};
pub use state::RobotState;

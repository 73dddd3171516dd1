//! `sim-core`: the robot model (URDF + config), rapier physics, terrain and the batched
//! pose-tracking environment that actor processes step.

pub mod env;
pub mod eval;
pub mod physics;
pub mod robot;
pub mod setup;
pub mod task;
pub mod terrain;

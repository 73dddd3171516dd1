//! `sim-core`: the robot model (URDF + config), rapier physics, terrain and the batched
//! pose-tracking environment that actor processes step.

pub mod robot;
pub mod physics;
pub mod terrain;
pub mod env;

//! Batches of environments: one robot per rapier world, each on one terrain tile, stepped in
//! parallel with rayon; and the bank of stable initial states that resets draw from.

mod bank;
mod batch;

pub use bank::{standing_posture, BankConfig, InitialState, InitialStateBank};
pub use batch::{EnvBatch, EnvSlot};

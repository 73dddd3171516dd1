//! The pose-tracking task of Portela et al.: commands from the fixed-base workspace moved by a
//! random body transform, keypoint observations and rewards, terrain curriculum and domain
//! randomization, over a parallel batch of robots.

pub mod commands;
pub mod config;
pub mod curriculum;
pub mod env;
pub mod ik;
pub mod keypoints;
pub mod observation;
pub mod reach;
pub mod rewards;
pub mod statics;
pub mod workspace;

pub use config::TaskConfig;
pub use env::{
    CommandRecord, CommandStart, EpisodeEnd, EpisodeStats, PoseTrackingEnv, StepOutput, WindowMeans,
};
pub use observation::{ObsGroup, ObsLayout};
pub use workspace::Workspace;

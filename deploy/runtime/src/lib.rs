//! `wbc-deploy`: runs an exported whole-body pose-tracking policy on a robot, without libtorch.
//!
//! A bundle is the directory the learner exports (`learner::export`): `manifest.json` plus
//! `policy.safetensors` (this crate reads those two; `policy.pt` / `policy.onnx` are for Python
//! and ONNX stacks). [`Policy::load`] validates everything before the robot moves: format
//! version, observation layout (every group known, sized for the robot, summing to the network
//! input), joint lists, tensor names, shapes, dtypes and finiteness; [`Policy::load_checked`]
//! also checks the bundle against the caller's robot ([`Expectations`]). Each refusal is a
//! [`LoadError`] variant that names the problem.
//!
//! Each control step the state estimator fills a [`RobotState`] (base orientation in the world,
//! base-frame velocities, joint positions/velocities in the bundle's joint order, end-effector
//! pose and the commanded pose, both in the world frame) and [`Policy::act`] returns the joint
//! position targets for the PD controllers (gains: [`Policy::stiffness`] / [`Policy::damping`]):
//!
//! ```no_run
//! use wbc_deploy::{Expectations, Policy, Pose, Quat};
//! let joints: Vec<String> = vec![/* the robot's joint names, in its order */];
//! let mut policy = Policy::load_checked(
//!     "export",
//!     &Expectations { joint_names: Some(joints), policy_rate_hz: Some(50.0), ..Default::default() },
//! )?;
//! let mut state = policy.new_state();
//! loop {
//!     // ... fill `state` from the estimator and the command source ...
//!     state.ee_target = Pose::new([0.6, 0.0, 0.5], Quat::IDENTITY);
//!     let q_target = policy.try_act(&state)?;
//!     // ... send q_target to the joint controllers, wait for the next 1/policy_rate_hz tick ...
//! #   let _ = q_target; break;
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The observation is the one training builds (`sim_core::task::observation`, noise off),
//! index by index, in the manifest's group order; the network is a plain-Rust f32 MLP that
//! matches the TorchScript export to 1e-5. Inference allocates nothing.
pub mod error;
pub mod manifest;
pub mod mlp;
pub mod observation;
pub mod policy;

pub use error::{LoadError, StateError};
pub use manifest::{target_max_rates, Manifest, SUPPORTED_FORMAT_VERSION};
pub use mlp::{Activation, Network};
pub use observation::{keypoint_offsets, ObsGroup, Pose, Quat, RobotState};
pub use policy::{Expectations, Policy, Stats};

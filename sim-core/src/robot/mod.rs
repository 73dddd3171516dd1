//! Robot description: URDF loading, fixed-joint merging, the robot config and actuators.

pub mod actuator;
pub mod config;
pub mod error;
pub mod mass;
pub mod model;
pub mod urdf;

pub use actuator::DcMotor;
pub use config::{ActuatedJoint, Robot, RobotConfig};
pub use error::ModelError;
pub use mass::MassProps;
pub use model::{Body, Collider, Frame, Joint, JointKind, RobotModel, Shape};
pub use urdf::{load_urdf_file, load_urdf_str};

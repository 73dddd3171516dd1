//! The robot as the simulator sees it: rigid bodies (fixed-joint chains already merged),
//! the movable joints between them, and collision primitives.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Unit, Vector3};

use super::mass::MassProps;

/// A collision primitive. Cylinders and capsules have their axis along local z, as in URDF.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Box { half_extents: Vector3<f64> },
    Cylinder { radius: f64, half_length: f64 },
    Capsule { radius: f64, half_length: f64 },
    Sphere { radius: f64 },
}

#[derive(Clone, Debug)]
pub struct Collider {
    /// The URDF link this primitive was declared on.
    pub link: String,
    pub shape: Shape,
    /// Pose of the primitive in its body's frame.
    pub pose: Isometry3<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
}

/// A movable joint. Its child body's frame is the URDF frame of the joint's child link.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    /// Child body frame in the parent body frame at zero joint position.
    pub origin: Isometry3<f64>,
    /// Joint axis in the child (equivalently the joint) frame.
    pub axis: Unit<Vector3<f64>>,
    pub lower: f64,
    pub upper: f64,
    pub effort: f64,
    pub velocity: f64,
}

impl Joint {
    /// Whether the joint position is bounded (continuous joints are not).
    pub fn is_limited(&self) -> bool {
        self.kind != JointKind::Continuous
    }
}

/// One simulated rigid body: a link reached through a movable joint (or the root) together with
/// every link rigidly attached to it through fixed joints.
#[derive(Clone, Debug)]
pub struct Body {
    /// Name of the link whose frame is the body frame.
    pub name: String,
    /// Every URDF link merged into this body, the body's own first.
    pub links: Vec<String>,
    pub mass: MassProps,
    pub colliders: Vec<Collider>,
    /// The joint whose child this body is; `None` for the root.
    pub parent_joint: Option<usize>,
}

/// Where a URDF link's frame sits: on which body, and at which pose in that body's frame.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub body: usize,
    pub pose: Isometry3<f64>,
}

/// A loaded robot. Bodies are ordered so that a parent always precedes its children
/// (body 0 is the root); `joints[j].child` is a body whose `parent_joint` is `Some(j)`.
#[derive(Clone, Debug)]
pub struct RobotModel {
    pub name: String,
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub frames: BTreeMap<String, Frame>,
}

impl RobotModel {
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass.mass).sum()
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    pub fn frame(&self, link: &str) -> Option<&Frame> {
        self.frames.get(link)
    }

    /// Poses of every body in the root frame for joint positions `q` (indexed like `joints`).
    pub fn forward_kinematics(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.bodies.len()];
        for (i, body) in self.bodies.iter().enumerate().skip(1) {
            let ji = body.parent_joint.expect("non-root body has a joint");
            let j = &self.joints[ji];
            poses[i] = poses[j.parent] * j.origin * joint_motion(j, q[ji]);
        }
        poses
    }
}

/// The transform a joint adds at position `q` (rotation about, or translation along, its axis).
pub fn joint_motion(joint: &Joint, q: f64) -> Isometry3<f64> {
    match joint.kind {
        JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::UnitQuaternion::from_axis_angle(&joint.axis, q),
        ),
        JointKind::Prismatic => {
            Isometry3::translation(joint.axis.x * q, joint.axis.y * q, joint.axis.z * q)
        }
    }
}

//! Model collision primitives → parry shapes: the one place that knows parry cylinders are
//! y-aligned while URDF's are z-aligned.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::prelude::SharedShape;

use crate::robot::Shape;

/// The parry shape for `shape` and the pose to give it, for a primitive at `pose` in its body.
pub fn parry_shape(shape: &Shape, pose: &Isometry3<f64>) -> (SharedShape, Isometry3<f64>) {
    match shape {
        Shape::Box { half_extents: h } => (
            SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            *pose,
        ),
        Shape::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::cylinder(*half_length as f32, *radius as f32),
            pose * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        ),
        Shape::Capsule {
            radius,
            half_length,
        } => (
            SharedShape::capsule_z(*half_length as f32, *radius as f32),
            *pose,
        ),
        Shape::Sphere { radius } => (SharedShape::ball(*radius as f32), *pose),
    }
}

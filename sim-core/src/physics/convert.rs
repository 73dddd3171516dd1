//! nalgebra (f64, our kinematics) ↔ glam (f32, rapier's public math types).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

pub fn vec_to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

pub fn vec_from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

pub fn rot_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    let q = q.quaternion();
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

pub fn rot_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ))
}

pub fn pose_to_glam(p: &Isometry3<f64>) -> Pose {
    Pose::from_parts(vec_to_glam(&p.translation.vector), rot_to_glam(&p.rotation))
}

pub fn pose_from_glam(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_glam(p.translation)),
        rot_from_glam(p.rotation),
    )
}

/// A rotation taking the x axis onto `axis` (rapier's revolute and prismatic joints act about
/// and along their local x axis).
pub fn x_onto(axis: &nalgebra::Unit<Vector3<f64>>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // axis = -x: any half turn about an axis orthogonal to x.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

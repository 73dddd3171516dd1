//! The pose command as keypoints: three vertices of a cube of side `L` centred on the end
//! effector and aligned with it. Position and orientation errors both become distances, so one
//! kernel rewards both and no angle wrap-around enters the observation.

use nalgebra::{Isometry3, Point3, Vector3};

/// Offsets of the three keypoints in the end-effector frame, for a cube of side `side`.
/// Three vertices that pairwise share no edge (an equilateral triangle of face diagonals), so
/// every axis is weighted alike; no three cube vertices are collinear, so they fix the pose.
pub fn offsets(side: f64) -> [Vector3<f64>; 3] {
    let a = side / 2.0;
    [
        Vector3::new(a, a, a),
        Vector3::new(-a, -a, a),
        Vector3::new(a, -a, -a),
    ]
}

/// World positions of the keypoints of `pose`.
pub fn keypoints(pose: &Isometry3<f64>, side: f64) -> [Point3<f64>; 3] {
    offsets(side).map(|o| pose * Point3::from(o))
}

/// Per-keypoint distances between two poses' keypoints.
pub fn distances(a: &[Point3<f64>; 3], b: &[Point3<f64>; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| (a[k] - b[k]).norm())
}

/// Position error [m] and geodesic orientation error [rad] between two poses.
pub fn pose_error(measured: &Isometry3<f64>, target: &Isometry3<f64>) -> (f64, f64) {
    let dp = (measured.translation.vector - target.translation.vector).norm();
    let dr = measured.rotation.angle_to(&target.rotation);
    (dp, dr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn keypoints_are_cube_vertices_around_the_pose() {
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
        );
        let k = keypoints(&pose, 0.3);
        for p in &k {
            // Each vertex is half a space diagonal from the centre.
            assert!(((p - Point3::new(1.0, 2.0, 3.0)).norm() - 0.15 * 3f64.sqrt()).abs() < 1e-12);
        }
        // Face diagonals between them.
        assert!(((k[0] - k[1]).norm() - 0.3 * 2f64.sqrt()).abs() < 1e-12);
    }

    /// Keypoint distances against an independent rotation-error computation: for a pure rotation
    /// by angle θ about axis u, a vertex at offset o moves by 2 sin(θ/2) · |o × u| (chord length of
    /// its circle), and the geodesic error is θ.
    #[test]
    fn keypoint_distance_matches_rotation_geometry() {
        let axis = Vector3::new(0.2, -0.5, 0.8).normalize();
        let theta = 0.4;
        let target = Isometry3::identity();
        let measured = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), theta),
        );
        let d = distances(&keypoints(&measured, 0.3), &keypoints(&target, 0.3));
        for (k, o) in offsets(0.3).iter().enumerate() {
            let expected = 2.0 * (theta / 2.0).sin() * o.cross(&axis).norm();
            assert!((d[k] - expected).abs() < 1e-12, "{} vs {expected}", d[k]);
        }
        let (dp, dr) = pose_error(&measured, &target);
        assert!(dp.abs() < 1e-12 && (dr - theta).abs() < 1e-12);
    }

    #[test]
    fn pure_translation_moves_every_keypoint_equally() {
        let t = Isometry3::translation(0.03, -0.04, 0.0);
        let d = distances(&keypoints(&t, 0.3), &keypoints(&Isometry3::identity(), 0.3));
        assert!(d.iter().all(|x| (x - 0.05).abs() < 1e-12));
    }
}

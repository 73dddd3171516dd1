//! Command sampling: a pre-sampled fixed-base pose, moved by a random body transform T∆ (as if
//! the base had moved), placed relative to the robot's current heading, and resampled while it
//! would lie less than `terrain_clearance` above the terrain.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use super::config::CommandConfig;
use super::workspace::Workspace;

/// The robot's heading frame: base position with yaw only, so a command does not inherit the
/// momentary roll and pitch of the trunk.
pub fn heading_frame(base: &Isometry3<f64>) -> Isometry3<f64> {
    let (_, _, yaw) = base.rotation.euler_angles();
    Isometry3::from_parts(
        base.translation,
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// A random body transform T∆ within the configured ranges.
pub fn body_transform<R: Rng>(c: &CommandConfig, rng: &mut R) -> Isometry3<f64> {
    let u = |r: [f64; 2], rng: &mut R| {
        if r[0] < r[1] {
            rng.random_range(r[0]..=r[1])
        } else {
            r[0]
        }
    };
    let (x, y, z) = (u(c.body_x, rng), u(c.body_y, rng), u(c.body_z, rng));
    let (ro, pi, ya) = (u(c.body_rpy, rng), u(c.body_rpy, rng), u(c.body_rpy, rng));
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(ro, pi, ya),
    )
}

/// Draws a command in the env's world frame. `ground_max(x, y)` is the coarse terrain height
/// (highest point of the patch) at env-world (x, y). Returns the pose and how many draws were
/// rejected for lying too low.
pub fn sample_command<R: Rng>(
    workspace: &Workspace,
    config: &CommandConfig,
    base: &Isometry3<f64>,
    ground_max: impl Fn(f64, f64) -> f64,
    rng: &mut R,
) -> (Isometry3<f64>, usize) {
    let frame = heading_frame(base);
    let mut rejected = 0;
    loop {
        let target = frame * body_transform(config, rng) * workspace.draw(rng);
        let p = target.translation.vector;
        if p.z >= ground_max(p.x, p.y) + config.terrain_clearance
            || rejected >= config.max_resamples
        {
            return (target, rejected);
        }
        rejected += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn body_transforms_stay_in_range() {
        let c = CommandConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (mut zmin, mut zmax) = (f64::MAX, f64::MIN);
        for _ in 0..5000 {
            let t = body_transform(&c, &mut rng);
            let p = t.translation.vector;
            assert!(p.x.abs() <= 0.2 && p.y.abs() <= 0.2 && p.z >= -0.3 && p.z <= 0.1);
            let (r, pi, y) = t.rotation.euler_angles();
            let lim = std::f64::consts::FRAC_PI_6 + 1e-9;
            assert!(
                r.abs() <= lim && pi.abs() <= lim && y.abs() <= lim,
                "{r} {pi} {y}"
            );
            zmin = zmin.min(p.z);
            zmax = zmax.max(p.z);
        }
        // The whole range is used, not a corner of it.
        assert!(zmin < -0.28 && zmax > 0.08);
    }

    #[test]
    fn heading_frame_drops_roll_and_pitch() {
        let base = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7),
        );
        let h = heading_frame(&base);
        let (r, p, y) = h.rotation.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12 && (y - 0.7).abs() < 1e-9);
        assert_eq!(h.translation, base.translation);
    }
}

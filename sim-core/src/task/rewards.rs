//! Reward terms as pure functions of what the env measured, so each can be checked on a
//! hand-built state. The env weighs them with `RewardConfig` and logs each separately.

use nalgebra::Vector3;

use super::config::{RewardConfig, TrackingKernel};

/// The terms in logging order.
pub const TERM_NAMES: [&str; 12] = [
    "tracking",
    "progress",
    "keypoint_distance",
    "feet_contact_force",
    "initial_leg_joints",
    "joint_torque",
    "joint_acceleration",
    "action_rate",
    "joint_target_limits",
    "termination",
    "base_motion",
    "trunk_plan",
];
pub const NUM_TERMS: usize = TERM_NAMES.len();

/// Terms that are not rates and so are never multiplied by dt: progress is a telescoping sum
/// of distance gains (its total over a command is the metres gained, whatever the control
/// rate; scaled by 0.02 s it paid ≈ 1 per command against ≈ 55 for standing and the policy
/// never left its stance), and termination is a one-off event.
const NOT_RATES: [usize; 2] = [1, 9];

/// Tracking kernel on keypoint distances: (1/T_r) Σ_k exp(−d_k/σ). Decreases with the error.
pub fn tracking_keypoints(distances: &[f64; 3], sigma: f64, window: f64) -> f64 {
    distances.iter().map(|d| (-d / sigma).exp()).sum::<f64>() / window
}

/// The comparison variant: (1/T_r) exp(−(Δpos + Δrot)/σ).
pub fn tracking_pose(pos_err: f64, rot_err: f64, sigma: f64, window: f64) -> f64 {
    (-(pos_err + rot_err) / sigma).exp() / window
}

/// Progress: (1/3) Σ_k (best_k − d_k) over keypoints that improve on their best distance so
/// far in this command, then the bests update. Never negative.
pub fn progress(distances: &[f64; 3], best: &mut [f64; 3]) -> f64 {
    let mut r = 0.0;
    for k in 0..3 {
        if !best[k].is_finite() {
            // No best yet (a fresh command): this distance is the first, not an improvement.
            best[k] = distances[k];
        } else if distances[k] < best[k] {
            r += best[k] - distances[k];
            best[k] = distances[k];
        }
    }
    r / 3.0
}

/// Mean keypoint distance [m]: a dense term, paid at every step of a command (not only in the
/// tracking window). Not in the paper (default weight 0). With a negative weight its gradient
/// does not vanish with the error as the exponential kernel's does (exp(−d/σ) is flat at
/// d ≫ σ), and unlike progress it cannot be earned by jitter: it is a function of the state.
pub fn keypoint_distance(distances: &[f64; 3]) -> f64 {
    distances.iter().sum::<f64>() / 3.0
}

/// Σ_i max(F_i − threshold, 0), only when every foot is in contact (F_i > threshold).
pub fn feet_contact_force(forces: &[f64], threshold: f64) -> f64 {
    if forces.iter().all(|&f| f > threshold) {
        forces.iter().map(|f| (f - threshold).max(0.0)).sum()
    } else {
        0.0
    }
}

/// Σ over leg joints of exp(−|q_init − q|/σ).
pub fn initial_leg_joints(q: &[f64], q_init: &[f64], sigma: f64) -> f64 {
    q.iter()
        .zip(q_init)
        .map(|(a, b)| (-(a - b).abs() / sigma).exp())
        .sum()
}

pub fn sum_sq(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum()
}

/// Squared trunk speed, |v|² [m²/s²] + |ω|² [rad²/s²], paid only in the tracking window. Not in
/// the paper (default weight 0). The window is where the end effector should hold its pose, and
/// there any trunk sway moves it: the shipped policy with its base held still reaches 41 % of
/// the held-out commands within 5 cm and 10°, against 29 % free (docs/RESULTS.md, session 21).
/// Outside the window the trunk may move as the reach needs. At weight −50 it showed no effect
/// over 250 iterations against a control run (session 22): the policy's own sway is a few
/// cm/s, where a squared cost barely pulls, and most of what it charges in training is noise.
pub fn base_motion(active: bool, lin_vel: &Vector3<f64>, ang_vel: &Vector3<f64>) -> f64 {
    if active {
        lin_vel.norm_squared() + ang_vel.norm_squared()
    } else {
        0.0
    }
}

/// How near the trunk is to the pose planned for the command: exp(−(Δpos + Δrot)/σ), with
/// Δpos [m] and Δrot [rad] the trunk's distance from the feet-kept whole-body solve's trunk
/// (`reach::ReachSolver::plan`), 0 without a plan. Not in the paper (weight 0 by default).
/// The shipped policy settles 9.7 cm / 18.9° off the commands that need the trunk moved, and
/// no controller here reaches them to imitate (docs/RESULTS.md, session 28); the tracking
/// kernel says only how far the hand is, this says where the trunk should go for it.
/// A width of 0 (the term off; the config refuses it with a weight) pays 0, not 0/0.
pub fn trunk_plan(error: Option<(f64, f64)>, sigma: f64) -> f64 {
    match error {
        Some((pos, rot)) if sigma > 0.0 => (-(pos + rot) / sigma).exp(),
        _ => 0.0,
    }
}

/// L1 distance of joint targets beyond their limits.
pub fn target_limit_violation(targets: &[f64], limits: &[(f64, f64)]) -> f64 {
    targets
        .iter()
        .zip(limits)
        .map(|(t, (lo, hi))| (t - hi).max(0.0) + (lo - t).max(0.0))
        .sum()
}

/// Everything one control step of one env measured, in the units the terms take.
pub struct StepMeasures<'a> {
    pub tracking_active: bool,
    pub distances: [f64; 3],
    pub pos_err: f64,
    pub rot_err: f64,
    pub foot_forces: &'a [f64],
    pub leg_q: &'a [f64],
    pub leg_q_init: &'a [f64],
    pub tau: &'a [f64],
    pub qd: &'a [f64],
    pub qd_prev: &'a [f64],
    pub action: &'a [f64],
    pub action_prev: &'a [f64],
    pub targets: &'a [f64],
    pub limits: &'a [(f64, f64)],
    /// The trunk's linear [m/s] and angular [rad/s] velocity after the step.
    pub base_lin_vel: Vector3<f64>,
    pub base_ang_vel: Vector3<f64>,
    /// The step ended the episode in failure (knee/base contact), not by time-out.
    pub terminated: bool,
    /// The trunk's position [m] and orientation [rad] error from the command's planned trunk
    /// pose; `None` when the env plans none (the `trunk_plan` term off).
    pub trunk_plan_err: Option<(f64, f64)>,
}

/// Weighted terms (already multiplied by dt when `scale_by_dt`) into `out`; returns the total.
pub fn compute(
    c: &RewardConfig,
    m: &StepMeasures,
    best: &mut [f64; 3],
    window: f64,
    dt: f64,
    out: &mut [f64; NUM_TERMS],
) -> f64 {
    let tracking = if m.tracking_active {
        match c.tracking_kernel {
            TrackingKernel::Keypoints => tracking_keypoints(&m.distances, c.tracking.sigma, window),
            TrackingKernel::PositionOrientation => {
                tracking_pose(m.pos_err, m.rot_err, c.tracking.sigma, window)
            }
        }
    } else {
        0.0
    };
    let acc = m.qd.iter().zip(m.qd_prev).map(|(a, b)| (a - b) / dt);
    let raw = [
        tracking,
        progress(&m.distances, best),
        keypoint_distance(&m.distances),
        feet_contact_force(m.foot_forces, c.feet_contact_threshold),
        initial_leg_joints(m.leg_q, m.leg_q_init, c.initial_leg_joints.sigma),
        sum_sq(m.tau.iter().copied()),
        sum_sq(acc),
        sum_sq(m.action.iter().zip(m.action_prev).map(|(a, b)| a - b)),
        target_limit_violation(m.targets, m.limits),
        m.terminated as u8 as f64,
        base_motion(m.tracking_active, &m.base_lin_vel, &m.base_ang_vel),
        trunk_plan(m.trunk_plan_err, c.trunk_plan.sigma),
    ];
    let weights = [
        c.tracking.weight,
        c.progress.weight,
        c.keypoint_distance.weight,
        c.feet_contact_force.weight,
        c.initial_leg_joints.weight,
        c.joint_torque.weight,
        c.joint_acceleration.weight,
        c.action_rate.weight,
        c.joint_target_limits.weight,
        c.termination.weight,
        c.base_motion.weight,
        c.trunk_plan.weight,
    ];
    let scale = if c.scale_by_dt { dt } else { 1.0 };
    let mut total = 0.0;
    for k in 0..NUM_TERMS {
        let s = if NOT_RATES.contains(&k) { 1.0 } else { scale };
        out[k] = raw[k] * weights[k] * s;
        total += out[k];
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_kernel_decreases_with_error_and_peaks_at_three_over_window() {
        let perfect = tracking_keypoints(&[0.0; 3], 0.05, 2.0);
        assert!((perfect - 1.5).abs() < 1e-12);
        let off = tracking_keypoints(&[0.05; 3], 0.05, 2.0);
        assert!((off - 1.5 * (-1f64).exp()).abs() < 1e-12);
        assert!(tracking_keypoints(&[0.1; 3], 0.05, 2.0) < off);
        assert!(tracking_pose(0.1, 0.1, 0.15, 2.0) < tracking_pose(0.0, 0.0, 0.15, 2.0));
    }

    #[test]
    fn progress_pays_only_improvement_on_the_best_so_far() {
        let mut best = [1.0, 1.0, 1.0];
        assert!((progress(&[0.7, 0.8, 1.0], &mut best) - (0.3 + 0.2) / 3.0).abs() < 1e-12);
        assert_eq!(best, [0.7, 0.8, 1.0]);
        // Moving away pays nothing and keeps the bests.
        assert_eq!(progress(&[0.9, 0.9, 1.1], &mut best), 0.0);
        assert_eq!(best, [0.7, 0.8, 1.0]);
        assert!(progress(&[0.6, 0.9, 0.9], &mut best) > 0.0);
    }

    #[test]
    fn feet_force_needs_all_feet() {
        assert_eq!(feet_contact_force(&[100.0, 100.0, 0.5, 100.0], 1.0), 0.0);
        assert!((feet_contact_force(&[11.0, 21.0, 31.0, 41.0], 1.0) - 100.0).abs() < 1e-12);
    }

    #[test]
    fn initial_leg_kernel_is_one_per_joint_at_the_initial_pose() {
        let q = [0.1, -0.2, 0.3];
        assert!((initial_leg_joints(&q, &q, 0.05) - 3.0).abs() < 1e-12);
        assert!(initial_leg_joints(&[0.15, -0.2, 0.3], &q, 0.05) < 3.0);
    }

    #[test]
    fn limit_violation_is_l1_outside_only() {
        let lim = [(-1.0, 1.0), (-1.0, 1.0)];
        assert_eq!(target_limit_violation(&[0.5, -0.5], &lim), 0.0);
        assert!((target_limit_violation(&[1.25, -1.5], &lim) - 0.75).abs() < 1e-12);
    }

    /// A step with everything at rest and in range, no tracking, no termination; tests
    /// override what they probe.
    fn at_rest<'a>(foot_forces: &'a [f64], tau: &'a [f64]) -> StepMeasures<'a> {
        StepMeasures {
            tracking_active: false,
            distances: [0.0; 3],
            pos_err: 0.0,
            rot_err: 0.0,
            foot_forces,
            leg_q: &[0.0; 12],
            leg_q_init: &[0.0; 12],
            tau,
            qd: &[0.0; 18],
            qd_prev: &[0.0; 18],
            action: &[0.0; 18],
            action_prev: &[0.0; 18],
            targets: &[0.0; 18],
            limits: &[(-1.0, 1.0); 18],
            base_lin_vel: Vector3::zeros(),
            base_ang_vel: Vector3::zeros(),
            terminated: false,
            trunk_plan_err: None,
        }
    }

    #[test]
    fn compute_weighs_and_scales_by_dt() {
        let c = RewardConfig::default();
        let mut best = [f64::INFINITY; 3];
        let mut fresh = [f64::INFINITY; 3];
        assert_eq!(
            progress(&[0.5; 3], &mut fresh),
            0.0,
            "a fresh command pays no progress"
        );
        let m = StepMeasures {
            tracking_active: true,
            terminated: true,
            ..at_rest(&[50.0; 4], &[10.0; 18])
        };
        let mut out = [0.0; NUM_TERMS];
        let total = compute(&c, &m, &mut best, 2.0, 0.02, &mut out);
        assert!((out[0] - 13.0 * 1.5 * 0.02).abs() < 1e-12);
        assert_eq!(out[1], 0.0, "no improvement on a best of 0");
        assert_eq!(
            out[2], 0.0,
            "the dense distance term is off by default (the paper)"
        );
        assert!((out[3] - 0.015 * 4.0 * 49.0 * 0.02).abs() < 1e-12);
        assert!((out[4] - 0.4 * 12.0 * 0.02).abs() < 1e-12);
        assert!((out[5] - (-3e-5) * 18.0 * 100.0 * 0.02).abs() < 1e-12);
        assert!((total - out.iter().sum::<f64>()).abs() < 1e-12);
        // The paper has no termination penalty: its default weight is 0, and it is per event.
        assert_eq!(out[9], 0.0);
        let c = RewardConfig {
            termination: crate::task::config::Term {
                weight: -10.0,
                sigma: 0.0,
            },
            ..RewardConfig::default()
        };
        compute(&c, &m, &mut best, 2.0, 0.02, &mut out);
        assert_eq!(out[9], -10.0);
    }

    #[test]
    fn progress_is_paid_in_metres_not_per_second() {
        let c = RewardConfig::default();
        let m = StepMeasures {
            distances: [0.4; 3],
            ..at_rest(&[0.0; 4], &[0.0; 18])
        };
        let mut out = [0.0; NUM_TERMS];
        for dt in [0.02, 0.01] {
            let mut best = [0.5; 3];
            compute(&c, &m, &mut best, 2.0, dt, &mut out);
            assert!((out[1] - 80.0 * 0.1).abs() < 1e-9, "dt {dt}: {}", out[1]);
            assert_eq!(best, [0.4; 3]);
        }
    }

    #[test]
    fn keypoint_distance_is_a_dense_rate_outside_the_window_too() {
        let c = RewardConfig {
            keypoint_distance: crate::task::config::Term {
                weight: -10.0,
                sigma: 0.0,
            },
            ..RewardConfig::default()
        };
        let mut out = [0.0; NUM_TERMS];
        let mut paid = Vec::new();
        for d in [0.1, 0.4, 0.9] {
            let m = StepMeasures {
                tracking_active: false,
                distances: [d, 2.0 * d, 3.0 * d],
                ..at_rest(&[0.0; 4], &[0.0; 18])
            };
            for dt in [0.02, 0.01] {
                let mut best = [f64::INFINITY; 3];
                compute(&c, &m, &mut best, 2.0, dt, &mut out);
                assert!(
                    (out[2] - (-10.0) * 2.0 * d * dt).abs() < 1e-12,
                    "d {d}, dt {dt}: {}",
                    out[2]
                );
            }
            paid.push(out[2]);
        }
        assert!(paid[0] > paid[1] && paid[1] > paid[2], "{paid:?}");
    }

    #[test]
    fn base_motion_is_a_rate_of_squared_trunk_speed_in_the_window_only() {
        let c = RewardConfig {
            base_motion: crate::task::config::Term {
                weight: -5.0,
                sigma: 0.0,
            },
            ..RewardConfig::default()
        };
        let mut out = [0.0; NUM_TERMS];
        let moving = |active| StepMeasures {
            tracking_active: active,
            base_lin_vel: Vector3::new(0.1, -0.2, 0.0),
            base_ang_vel: Vector3::new(0.0, 0.0, 0.3),
            ..at_rest(&[0.0; 4], &[0.0; 18])
        };
        for dt in [0.02, 0.01] {
            let mut best = [f64::INFINITY; 3];
            compute(&c, &moving(true), &mut best, 2.0, dt, &mut out);
            // |v|² = 0.05, |ω|² = 0.09.
            assert!((out[10] - (-5.0) * 0.14 * dt).abs() < 1e-12, "{}", out[10]);
            compute(&c, &moving(false), &mut best, 2.0, dt, &mut out);
            assert_eq!(out[10], 0.0, "outside the window the trunk may move");
        }
        let still = StepMeasures {
            tracking_active: true,
            ..at_rest(&[0.0; 4], &[0.0; 18])
        };
        compute(&c, &still, &mut [f64::INFINITY; 3], 2.0, 0.02, &mut out);
        assert_eq!(out[10], 0.0, "a still trunk pays nothing");
        compute(
            &RewardConfig::default(),
            &moving(true),
            &mut [f64::INFINITY; 3],
            2.0,
            0.02,
            &mut out,
        );
        assert_eq!(out[10], 0.0, "off by default (the paper has no such term)");
    }

    #[test]
    fn trunk_plan_pays_a_rate_that_falls_with_the_trunk_error_and_nothing_without_a_plan() {
        let c = RewardConfig {
            trunk_plan: crate::task::config::Term {
                weight: 4.0,
                sigma: 0.1,
            },
            ..RewardConfig::default()
        };
        let mut out = [0.0; NUM_TERMS];
        let mut paid = |err| {
            let m = StepMeasures {
                trunk_plan_err: err,
                ..at_rest(&[0.0; 4], &[0.0; 18])
            };
            compute(&c, &m, &mut [f64::INFINITY; 3], 2.0, 0.02, &mut out);
            out[11]
        };
        assert!((paid(Some((0.0, 0.0))) - 4.0 * 0.02).abs() < 1e-12);
        // 5 cm and 0.05 rad off: one σ.
        let off = paid(Some((0.05, 0.05)));
        assert!((off - 4.0 * 0.02 * (-1f64).exp()).abs() < 1e-12, "{off}");
        assert!(paid(Some((0.1, 0.05))) < off);
        assert!(paid(Some((0.05, 0.1))) < off);
        assert_eq!(paid(None), 0.0);
        compute(
            &RewardConfig::default(),
            &StepMeasures {
                trunk_plan_err: Some((0.0, 0.0)),
                ..at_rest(&[0.0; 4], &[0.0; 18])
            },
            &mut [f64::INFINITY; 3],
            2.0,
            0.02,
            &mut out,
        );
        assert_eq!(out[11], 0.0, "off by default (the paper has no such term)");
    }
}

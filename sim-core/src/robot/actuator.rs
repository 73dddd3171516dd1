//! Joint actuator model: PD with a DC-motor torque–speed envelope (Isaac Lab's `DCMotor`).
//!
//! We compute the torque ourselves and apply it as an external joint torque, because rapier's
//! own joint motors either collapse a 50 kg robot (acceleration-based) or let it sink
//! (force-based), and its multibody motors expose no torque to penalise or log.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcMotor {
    /// Position gain [N·m/rad].
    pub kp: f64,
    /// Velocity gain [N·m·s/rad].
    pub kd: f64,
    /// Stall torque of the torque–speed line [N·m].
    pub saturation_effort: f64,
    /// Continuous torque limit [N·m].
    pub effort_limit: f64,
    /// No-load speed of the torque–speed line [rad/s].
    pub velocity_limit: f64,
    /// Reflected rotor inertia added to the joint [kg·m²]; keeps light wrist links stable.
    #[serde(default)]
    pub armature: f64,
}

impl DcMotor {
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("kp", self.kp),
            ("kd", self.kd),
            ("saturation_effort", self.saturation_effort),
            ("effort_limit", self.effort_limit),
            ("velocity_limit", self.velocity_limit),
            ("armature", self.armature),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        if self.velocity_limit == 0.0 {
            return Err("velocity_limit must be > 0".into());
        }
        Ok(())
    }

    /// Torque for target `q_target` at position `q`, velocity `qd`:
    /// τ = kp (q* − q) − kd q̇, clipped to [τ_min(q̇), τ_max(q̇)] with
    /// τ_max = clip(τ_sat (1 − q̇/q̇_max), 0, τ_lim) and τ_min = clip(τ_sat (−1 − q̇/q̇_max), −τ_lim, 0).
    #[inline]
    pub fn torque(&self, q_target: f64, q: f64, qd: f64) -> f64 {
        let tau = self.kp * (q_target - q) - self.kd * qd;
        let ratio = qd / self.velocity_limit;
        // max/min rather than clamp: clamp panics on NaN, and a NaN velocity must surface as a
        // physics failure downstream, not abort the process.
        let max = (self.saturation_effort * (1.0 - ratio))
            .max(0.0)
            .min(self.effort_limit);
        let min = (self.saturation_effort * (-1.0 - ratio))
            .min(0.0)
            .max(-self.effort_limit);
        tau.max(min).min(max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn anydrive() -> DcMotor {
        DcMotor {
            kp: 40.0,
            kd: 5.0,
            saturation_effort: 120.0,
            effort_limit: 80.0,
            velocity_limit: 7.5,
            armature: 0.0,
        }
    }

    #[test]
    fn pd_inside_envelope() {
        let m = anydrive();
        assert!((m.torque(0.5, 0.0, 1.0) - (40.0 * 0.5 - 5.0)).abs() < 1e-12);
    }

    #[test]
    fn clipped_by_effort_limit_at_rest() {
        assert_eq!(anydrive().torque(10.0, 0.0, 0.0), 80.0);
        assert_eq!(anydrive().torque(-10.0, 0.0, 0.0), -80.0);
    }

    #[test]
    fn torque_speed_line_limits_fast_joints() {
        // At q̇ = 5 rad/s: τ_max = 120 (1 − 5/7.5) = 40; τ_min = clip(120(−1 − 2/3)) = −80.
        let m = anydrive();
        assert!((m.torque(10.0, 0.0, 5.0) - 40.0).abs() < 1e-9);
        assert_eq!(m.torque(-10.0, 0.0, 5.0), -80.0);
        // Beyond the no-load speed the motor can only brake.
        assert_eq!(m.torque(10.0, 0.0, 8.0), 0.0);
    }
}

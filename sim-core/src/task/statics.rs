//! What the actuators hold when the robot stands still on its feet: the joint torques that
//! balance gravity in a configuration, and the lead a PD target needs over its joint to hold
//! it there (`τ / kp`). A position-controlled leg sags under its load; a controller that sends
//! the legs to a posture without this lead lands short of it by the load's sag, and the load
//! moves whenever the trunk or the arm does (docs/RESULTS.md, session 30: a leg law with the
//! standing stance's constant lead let the trunk drift 10 cm off its plan as the arm swung out).
//!
//! With four feet on the ground the robot is statically indeterminate: the feet can push
//! against each other (six internal force components) without changing the trunk's balance,
//! and every such set holds the same posture with other joint torques. The ground's reaction
//! here is the set that balances the robot's weight and its moment with the least sag, the
//! least squares of `τ / kp` over the joints (any set would hold the posture in a rigid
//! contact model; this one asks the least of the PD springs and of friction).

use nalgebra::{DMatrix, DVector, Point3, Vector3};

use crate::robot::{Frame, Robot};

/// The statics of one robot: its feet and each body's ancestry, computed once.
#[derive(Clone, Debug)]
pub struct Statics {
    feet: Vec<Frame>,
    /// For each actuated joint (policy order): the model joint and the bodies it carries
    /// (its child and every body below it).
    carried: Vec<(usize, Vec<usize>)>,
}

impl Statics {
    pub fn new(robot: &Robot) -> Self {
        let model = &robot.model;
        // Whether body `b` lies at or below body `top`.
        let below = |mut b: usize, top: usize| loop {
            if b == top {
                return true;
            }
            match model.bodies[b].parent_joint {
                Some(j) => b = model.joints[j].parent,
                None => return false,
            }
        };
        let carried = robot
            .joints
            .iter()
            .map(|a| {
                let child = model.joints[a.model_joint].child;
                let bodies = (0..model.bodies.len())
                    .filter(|&b| below(b, child))
                    .collect();
                (a.model_joint, bodies)
            })
            .collect();
        Self {
            feet: super::ik::foot_frames(robot),
            carried,
        }
    }

    /// The torque [N m] each actuated joint (policy order) must apply to hold the robot still
    /// in configuration `q` (policy order) with every foot on the ground, under `gravity` given
    /// in the base frame [m/s²] (pointing down), with `added` kg more on body `added_body`, at
    /// that body's centre of mass (as the simulator adds the payload). Writes into `tau`.
    pub fn holding_torques(
        &self,
        robot: &Robot,
        q: &[f64],
        gravity: &Vector3<f64>,
        (added_body, added): (usize, f64),
        tau: &mut [f64],
    ) {
        let model = &robot.model;
        let poses = model.forward_kinematics(&robot.to_model_order(q));
        // Each body's weight and where it acts.
        let weights: Vec<(Vector3<f64>, Vector3<f64>)> = model
            .bodies
            .iter()
            .zip(&poses)
            .enumerate()
            .map(|(b, (body, pose))| {
                let m = body.mass.mass + if b == added_body { added } else { 0.0 };
                ((pose * Point3::from(body.mass.com)).coords, gravity * m)
            })
            .collect();
        let total: Vector3<f64> = weights.iter().map(|(_, w)| w).sum();
        let com = weights
            .iter()
            .map(|(p, w)| p * w.norm())
            .sum::<Vector3<f64>>()
            / total.norm();
        let feet: Vec<Vector3<f64>> = self
            .feet
            .iter()
            .map(|f| (poses[f.body] * f.pose).translation.vector)
            .collect();
        // Each joint's torque is its gravity part plus a linear map of the foot forces:
        // τ = τ_g + C f, with C's block for foot i and joint j −(a_j × (p_i − o_j))ᵀ.
        let nj = self.carried.len();
        let nf = 3 * feet.len();
        let mut tau_g = DVector::zeros(nj);
        let mut c = DMatrix::zeros(nj, nf);
        for (k, (joint, bodies)) in self.carried.iter().enumerate() {
            let j = &model.joints[*joint];
            let frame = poses[j.child];
            let axis = frame.rotation * j.axis.into_inner();
            let origin = frame.translation.vector;
            let prismatic = j.kind == crate::robot::JointKind::Prismatic;
            // The generalised force of a force `w` at `p` on this joint.
            let lever = |p: &Vector3<f64>| {
                if prismatic {
                    axis
                } else {
                    axis.cross(&(p - origin))
                }
            };
            tau_g[k] = -bodies
                .iter()
                .map(|&b| lever(&weights[b].0).dot(&weights[b].1))
                .sum::<f64>();
            for (i, (f, p)) in self.feet.iter().zip(&feet).enumerate() {
                if bodies.contains(&f.body) {
                    let l = lever(p);
                    for d in 0..3 {
                        c[(k, 3 * i + d)] = -l[d];
                    }
                }
            }
        }
        // Balance of the whole robot: Σ f = −W, Σ (p − c) × f = 0.
        let mut a = DMatrix::zeros(6, nf);
        for (i, p) in feet.iter().enumerate() {
            let r = p - com;
            for d in 0..3 {
                a[(d, 3 * i + d)] = 1.0;
            }
            // (r × f) = [r]× f.
            let rx = r.cross_matrix();
            a.view_mut((3, 3 * i), (3, 3)).copy_from(&rx);
        }
        let mut b = DVector::zeros(6);
        b.rows_mut(0, 3).copy_from(&(-total));
        // min |K⁻¹ (τ_g + C f)|² + ε|f|² subject to A f = b (the KKT system).
        let kinv = DVector::from_iterator(nj, robot.joints.iter().map(|a| 1.0 / a.motor.kp));
        let wc = DMatrix::from_fn(nj, nf, |r, col| c[(r, col)] * kinv[r]);
        let wg = tau_g.component_mul(&kinv);
        let eps = 1e-9 * (wc.norm_squared() / nf as f64).max(1e-12);
        let mut kkt = DMatrix::zeros(nf + 6, nf + 6);
        let h = wc.transpose() * &wc + DMatrix::identity(nf, nf) * eps;
        kkt.view_mut((0, 0), (nf, nf)).copy_from(&h);
        kkt.view_mut((0, nf), (nf, 6)).copy_from(&a.transpose());
        kkt.view_mut((nf, 0), (6, nf)).copy_from(&a);
        let mut rhs = DVector::zeros(nf + 6);
        rhs.rows_mut(0, nf).copy_from(&(-(wc.transpose() * wg)));
        rhs.rows_mut(nf, 6).copy_from(&b);
        let f = kkt
            .lu()
            .solve(&rhs)
            .map(|x| x.rows(0, nf).into_owned())
            .unwrap_or_else(|| DVector::zeros(nf));
        let t = tau_g + c * f;
        tau.copy_from_slice(t.as_slice());
    }

    /// How far each actuated joint's PD target must lead its joint (policy order) to hold `q`
    /// still: the holding torque over the joint's stiffness, `q* − q = τ / kp`.
    pub fn holding_lead(
        &self,
        robot: &Robot,
        q: &[f64],
        gravity: &Vector3<f64>,
        added: (usize, f64),
        lead: &mut [f64],
    ) {
        self.holding_torques(robot, q, gravity, added, lead);
        for (l, a) in lead.iter_mut().zip(&robot.joints) {
            *l /= a.motor.kp;
        }
    }
}

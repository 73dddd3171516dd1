//! Damped-least-squares inverse kinematics of the arm with the base fixed: the model-based
//! baseline a fixed-base command set reduces to, and the scripted solution the tests use.

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Vector3, Vector6};

use crate::robot::Frame;
use crate::robot::Robot;

#[derive(Clone, Debug)]
pub struct IkConfig {
    pub damping: f64,
    pub iterations: usize,
    /// Stop when the position error is below this [m] and the orientation error below
    /// `tol_rot` [rad].
    pub tol_pos: f64,
    pub tol_rot: f64,
    /// Weight of the orientation error against the position error [m/rad].
    pub rot_weight: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping: 0.1,
            iterations: 100,
            tol_pos: 5e-4,
            tol_rot: 2e-3,
            rot_weight: 0.3,
        }
    }
}

/// End-effector pose in the base frame for joint positions `q` (policy order).
pub fn ee_in_base(robot: &Robot, q: &[f64]) -> Isometry3<f64> {
    let ee = ee_frame(robot);
    robot.model.forward_kinematics(&robot.to_model_order(q))[ee.body] * ee.pose
}

/// The end-effector frame (the pose-tracking task requires one).
fn ee_frame(robot: &Robot) -> &Frame {
    robot
        .model
        .frame(robot.config.ee_link.as_deref().expect("ee_link"))
        .expect("ee frame")
}

fn error(target: &Isometry3<f64>, at: &Isometry3<f64>, w: f64) -> Vector6<f64> {
    let dp = target.translation.vector - at.translation.vector;
    let dr = (target.rotation * at.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, w * dr.x, w * dr.y, w * dr.z)
}

/// One damped-least-squares step of the arm joints (the `arm` group, in group order) from `q`
/// (policy order) toward `target` (base frame): `Jᵀ (J Jᵀ + λ² I)⁻¹ e`, with `e` the pose error
/// (orientation weighted by `c.rot_weight`) and `J` its finite-difference Jacobian. Returns the
/// step and the error `e`; `None` where the system is singular.
pub fn dls_step(
    robot: &Robot,
    arm: &[usize],
    target: &Isometry3<f64>,
    q: &mut [f64],
    c: &IkConfig,
) -> Option<(DVector<f64>, Vector6<f64>)> {
    let h = 1e-6;
    let at = ee_in_base(robot, q);
    let e = error(target, &at, c.rot_weight);
    let mut jac = DMatrix::zeros(6, arm.len());
    for (k, &i) in arm.iter().enumerate() {
        let q0 = q[i];
        q[i] = q0 + h;
        let de = error(&ee_in_base(robot, q), &at, c.rot_weight);
        q[i] = q0;
        jac.set_column(k, &(de / h));
    }
    let jt = jac.transpose();
    let a = &jac * &jt + DMatrix::identity(6, 6) * (c.damping * c.damping);
    let y = a.lu().solve(&DVector::from_column_slice(e.as_slice()))?;
    Some((jt * y, e))
}

/// Solves for the arm joints (the `arm` group) that put the end effector at `target` (base
/// frame), starting from `q` (policy order, updated in place; other joints untouched), within
/// the joint limits. Returns the remaining (position, orientation) error.
pub fn solve(robot: &Robot, target: &Isometry3<f64>, q: &mut [f64], c: &IkConfig) -> (f64, f64) {
    let arm: Vec<usize> = robot.group("arm").collect();
    let limits: Vec<(f64, f64)> = arm.iter().map(|&i| joint_limits(robot, i)).collect();
    for _ in 0..c.iterations {
        let Some((dq, e)) = dls_step(robot, &arm, target, q, c) else {
            break;
        };
        let (pe, re) = (
            Vector3::new(e[0], e[1], e[2]).norm(),
            e.fixed_rows::<3>(3).norm() / c.rot_weight,
        );
        if pe < c.tol_pos && re < c.tol_rot {
            break;
        }
        for (k, &i) in arm.iter().enumerate() {
            q[i] = (q[i] + dq[k].clamp(-0.3, 0.3)).clamp(limits[k].0, limits[k].1);
        }
    }
    let e = error(target, &ee_in_base(robot, q), 1.0);
    (
        Vector3::new(e[0], e[1], e[2]).norm(),
        e.fixed_rows::<3>(3).norm(),
    )
}

/// Limits and weights of the whole-body solve: how far the trunk may move from its nominal
/// stance (feet fixed), how much dearer a trunk motion is than an arm motion, the balance term,
/// and how fast the controller's joint targets may move.
#[derive(Clone, Debug)]
pub struct WholeBodyIkConfig {
    pub arm: IkConfig,
    /// Trunk translation bounds in the nominal base frame [m] (x, y, z as [lo, hi]).
    pub base_x: [f64; 2],
    pub base_y: [f64; 2],
    pub base_z: [f64; 2],
    /// Trunk roll/pitch and yaw bounds [rad] (symmetric).
    pub base_tilt: f64,
    pub base_yaw: f64,
    /// Scale of the trunk's translation and rotation unknowns: below 1 makes a trunk motion
    /// cost (1/w)² times an equal arm-joint motion, so the arm reaches first.
    pub base_weight: f64,
    /// How far the centre of mass may stray from the support centre in plan view [m] before
    /// the solve pulls it back, and how hard (per metre beyond, against the pose error).
    pub com_margin: f64,
    pub com_weight: f64,
    /// Joint speed bound of the controller's targets [rad/s].
    pub max_rate: f64,
}

impl Default for WholeBodyIkConfig {
    /// Small trunk motions: on flat ground (64 evaluation commands) wider bounds fell more
    /// often, because the legs' PD sag roughly doubles every planned trunk motion.
    fn default() -> Self {
        Self {
            arm: IkConfig {
                iterations: 200,
                ..IkConfig::default()
            },
            base_x: [-0.04, 0.04],
            base_y: [-0.03, 0.03],
            base_z: [-0.04, 0.03],
            base_tilt: 0.10,
            base_yaw: 0.15,
            base_weight: 0.3,
            com_margin: 0.05,
            com_weight: 1.0,
            max_rate: 1.8,
        }
    }
}

impl WholeBodyIkConfig {
    /// The trunk held at its stance: a rate-limited, balance-aware arm IK (the imitation
    /// expert by default).
    pub fn arm_only() -> Self {
        Self {
            base_x: [0.0, 0.0],
            base_y: [0.0, 0.0],
            base_z: [0.0, 0.0],
            base_tilt: 0.0,
            base_yaw: 0.0,
            ..Self::default()
        }
    }
}

/// The bounds of the trunk displacement's six unknowns (translation, then scaled-axis
/// rotation: roll and pitch share the tilt bound).
fn trunk_bounds(c: &WholeBodyIkConfig) -> [(f64, f64); 6] {
    [
        (c.base_x[0], c.base_x[1]),
        (c.base_y[0], c.base_y[1]),
        (c.base_z[0], c.base_z[1]),
        (-c.base_tilt, c.base_tilt),
        (-c.base_tilt, c.base_tilt),
        (-c.base_yaw, c.base_yaw),
    ]
}

/// The balance residual: once the centre of mass `com` (plan view) strays more than
/// `com_margin` from the support centre, how far beyond it (weighted), else zero.
fn balance(
    support: nalgebra::Vector2<f64>,
    com: nalgebra::Vector2<f64>,
    c: &WholeBodyIkConfig,
) -> nalgebra::Vector2<f64> {
    let off = support - com;
    let beyond = (off.norm() - c.com_margin).max(0.0);
    if beyond > 0.0 {
        off * (beyond / off.norm()) * c.com_weight
    } else {
        nalgebra::Vector2::zeros()
    }
}

/// The finite-difference Jacobian of `residual(d, q)` at `r` in the scaled unknowns: the
/// trunk's six (carrying `base_weight`, so a trunk motion costs (1/w)² an equal joint
/// motion), then `joints`. It is minus the residual's derivative; the sign cancels in the
/// damped update.
fn trunk_jacobian(
    residual: &impl Fn(&[f64], &[f64]) -> DVector<f64>,
    r: &DVector<f64>,
    d: &[f64; 6],
    q: &mut [f64],
    joints: &[usize],
    base_weight: f64,
) -> DMatrix<f64> {
    let h = 1e-6;
    let mut jac = DMatrix::zeros(r.len(), 6 + joints.len());
    for k in 0..6 {
        let mut dd = *d;
        dd[k] += h;
        jac.set_column(k, &((r - residual(&dd, q)) * (base_weight / h)));
    }
    for (k, &i) in joints.iter().enumerate() {
        let q0 = q[i];
        q[i] = q0 + h;
        let col = (r - residual(d, q)) / h;
        q[i] = q0;
        jac.set_column(6 + k, &col);
    }
    jac
}

/// How a damped step in the scaled unknowns is taken: the trunk's part at most 5 cm or
/// 0.05 rad an iteration, each joint's at most `max_joint_step`, all within their bounds.
struct Step<'a> {
    bounds: &'a [(f64, f64); 6],
    joints: &'a [usize],
    limits: &'a [(f64, f64)],
    base_weight: f64,
    max_joint_step: f64,
}

impl Step<'_> {
    fn apply(&self, du: &DVector<f64>, d: &mut [f64; 6], q: &mut [f64]) {
        for k in 0..6 {
            let step = (du[k] * self.base_weight).clamp(-0.05, 0.05);
            d[k] = (d[k] + step).clamp(self.bounds[k].0, self.bounds[k].1);
        }
        let m = self.max_joint_step;
        for ((k, &i), (lo, hi)) in self.joints.iter().enumerate().zip(self.limits) {
            q[i] = (q[i] + du[6 + k].clamp(-m, m)).clamp(*lo, *hi);
        }
    }
}

/// The trunk displacement δ = (translation, scaled-axis rotation) as a transform.
fn displacement(d: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(d[0], d[1], d[2]),
        nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])),
    )
}

/// Whole-body IK with the feet fixed: finds a trunk displacement δ (in the nominal base frame)
/// and arm joints (`q`'s arm group, updated in place) with δ · ee(q) = `target` (nominal base
/// frame), preferring the arm (see `base_weight`). Returns δ; the legs follow from [`solve_foot`].
pub fn solve_whole_body(
    robot: &Robot,
    target: &Isometry3<f64>,
    q: &mut [f64],
    c: &WholeBodyIkConfig,
) -> Isometry3<f64> {
    let arm: Vec<usize> = robot.group("arm").collect();
    let limits: Vec<(f64, f64)> = arm.iter().map(|&i| joint_limits(robot, i)).collect();
    let base_lim = trunk_bounds(c);
    // The support centre: the stance's feet (legs as given, the default stance) in plan view.
    let feet = feet_in_base(robot, &foot_frames(robot), q);
    let support = (feet.iter().sum::<Vector3<f64>>() / feet.len() as f64).xy();
    let w = c.arm.rot_weight;
    let step = Step {
        bounds: &base_lim,
        joints: &arm,
        limits: &limits,
        base_weight: c.base_weight,
        max_joint_step: 0.3,
    };
    let mut d = [0.0f64; 6];
    // Residual: the pose error (6 rows) and, once the centre of mass strays more than
    // `com_margin` from the support centre, how far beyond it (2 rows), else 0.
    let residual = |d: &[f64], q: &[f64]| {
        let moved = displacement(d);
        let e = error(target, &(moved * ee_in_base(robot, q)), w);
        let com = (moved * Point3::from(com_in_base(robot, q))).coords.xy();
        let ec = balance(support, com, c);
        DVector::from_iterator(8, e.iter().copied().chain(ec.iter().copied()))
    };
    for _ in 0..c.arm.iterations {
        let r = residual(&d, q);
        let com_active = r[6] != 0.0 || r[7] != 0.0;
        if r.rows(0, 3).norm() < c.arm.tol_pos
            && r.rows(3, 3).norm() / w < c.arm.tol_rot
            && !com_active
        {
            break;
        }
        let mut jac = trunk_jacobian(&residual, &r, &d, q, &arm, c.base_weight);
        if !com_active {
            jac.rows_mut(6, 2).fill(0.0);
        }
        let jt = jac.transpose();
        let a = &jac * &jt + DMatrix::identity(8, 8) * (c.arm.damping * c.arm.damping);
        let Some(y) = a.lu().solve(&r) else {
            break;
        };
        step.apply(&(jt * y), &mut d, q);
    }
    displacement(&d)
}

/// How much a foot's miss [m] counts against the end effector's pose error in
/// [`solve_feet_kept`]: enough that the solve gives up reach before it drags a foot.
const FOOT_WEIGHT: f64 = 5.0;

/// Whole-body IK with the feet as constraints: a trunk displacement δ (nominal base frame,
/// within `c`'s trunk bounds) and every joint of `q` (policy order, updated in place; the
/// legs start at the stance whose feet are kept) with δ · ee(q) = `target` and every foot
/// where it stands, the centre of mass held near the support centre as in
/// [`solve_whole_body`]. Returns δ and the worst foot's miss [m]. Unlike
/// [`solve_whole_body`] followed by [`solve_foot`], the legs' reach bounds the trunk's motion
/// inside the solve, not after it.
pub fn solve_feet_kept(
    robot: &Robot,
    target: &Isometry3<f64>,
    q: &mut [f64],
    c: &WholeBodyIkConfig,
) -> (Isometry3<f64>, f64) {
    let joints: Vec<usize> = robot.group("legs").chain(robot.group("arm")).collect();
    let limits: Vec<(f64, f64)> = joints.iter().map(|&i| joint_limits(robot, i)).collect();
    let base_lim = trunk_bounds(c);
    let feet = foot_frames(robot);
    let ee = ee_frame(robot);
    let stance = feet_in_base(robot, &feet, q);
    let support = (stance.iter().sum::<Vector3<f64>>() / stance.len() as f64).xy();
    let w = c.arm.rot_weight;
    let rows = 6 + 3 * feet.len() + 2;
    let n = 6 + joints.len();
    let mut d = [0.0f64; 6];
    // Residual: the pose error (6), each foot's miss (3 each, weighted), and the centre of
    // mass beyond `com_margin` from the support centre (2; zero within it). One forward
    // kinematics pass gives all three.
    let residual = |d: &[f64], q: &[f64]| {
        let moved = displacement(d);
        let poses = robot.model.forward_kinematics(&robot.to_model_order(q));
        let mut r = DVector::zeros(rows);
        r.rows_mut(0, 6)
            .copy_from(&error(target, &(moved * poses[ee.body] * ee.pose), w));
        for (k, (f, p)) in feet.iter().zip(&stance).enumerate() {
            let at = moved * Point3::from((poses[f.body] * f.pose).translation.vector);
            r.rows_mut(6 + 3 * k, 3)
                .copy_from(&((p - at.coords) * FOOT_WEIGHT));
        }
        let com = (moved * Point3::from(com_of(robot, &poses))).coords.xy();
        r.rows_mut(rows - 2, 2).copy_from(&balance(support, com, c));
        r
    };
    let foot_miss = |r: &DVector<f64>| {
        (0..feet.len())
            .map(|k| r.rows(6 + 3 * k, 3).norm() / FOOT_WEIGHT)
            .fold(0.0, f64::max)
    };
    let step = Step {
        bounds: &base_lim,
        joints: &joints,
        limits: &limits,
        base_weight: c.base_weight,
        max_joint_step: 0.2,
    };
    let mut r = residual(&d, q);
    for _ in 0..c.arm.iterations {
        if r.rows(0, 3).norm() < c.arm.tol_pos
            && r.rows(3, 3).norm() / w < c.arm.tol_rot
            && foot_miss(&r) < 1e-3
            && r.rows(rows - 2, 2).norm() == 0.0
        {
            break;
        }
        let jac = trunk_jacobian(&residual, &r, &d, q, &joints, c.base_weight);
        let jt = jac.transpose();
        let a = &jt * &jac + DMatrix::identity(n, n) * (c.arm.damping * c.arm.damping);
        let Some(du) = a.lu().solve(&(&jt * &r)) else {
            break;
        };
        step.apply(&du, &mut d, q);
        r = residual(&d, q);
    }
    (displacement(&d), foot_miss(&r))
}

/// The whole robot's centre of mass in the base frame for joint positions `q` (policy order).
pub fn com_in_base(robot: &Robot, q: &[f64]) -> Vector3<f64> {
    com_of(
        robot,
        &robot.model.forward_kinematics(&robot.to_model_order(q)),
    )
}

/// The centre of mass for the bodies' poses `poses` (base frame).
fn com_of(robot: &Robot, poses: &[Isometry3<f64>]) -> Vector3<f64> {
    let (mut m, mut c) = (0.0, Vector3::zeros());
    for (b, pose) in robot.model.bodies.iter().zip(poses) {
        m += b.mass.mass;
        c += (pose * Point3::from(b.mass.com)).coords * b.mass.mass;
    }
    c / m
}

/// Joint `i`'s (policy order) position limits; ±∞ for an unlimited joint.
pub fn joint_limits(robot: &Robot, i: usize) -> (f64, f64) {
    let j = &robot.model.joints[robot.joints[i].model_joint];
    if j.is_limited() {
        (j.lower, j.upper)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    }
}

/// The actuated joints (policy order, base to tip) on the chain from the base to `body`.
pub fn chain_to(robot: &Robot, body: usize) -> Vec<usize> {
    let mut chain = Vec::new();
    let mut b = body;
    while let Some(j) = robot.model.bodies[b].parent_joint {
        if let Some(k) = robot.joints.iter().position(|a| a.model_joint == j) {
            chain.push(k);
        }
        b = robot.model.joints[j].parent;
    }
    chain.reverse();
    chain
}

/// The feet as frames (config order): a foot link is usually merged into its shank, so the
/// foot point is the frame's origin, not the body's (which sits on the knee axis).
pub fn foot_frames(robot: &Robot) -> Vec<Frame> {
    robot
        .config
        .feet
        .iter()
        .map(|l| *robot.model.frame(l).expect("validated by Robot::new"))
        .collect()
}

/// Foot points in the base frame for joint positions `q` (policy order).
pub fn feet_in_base(robot: &Robot, feet: &[Frame], q: &[f64]) -> Vec<Vector3<f64>> {
    let poses = robot.model.forward_kinematics(&robot.to_model_order(q));
    feet.iter()
        .map(|f| (poses[f.body] * f.pose).translation.vector)
        .collect()
}

/// Position IK of one leg: moves the `chain` joints of `q` (policy order, in place) so the
/// origin of `foot` sits at `target` (base frame). Returns the remaining distance [m].
pub fn solve_foot(
    robot: &Robot,
    chain: &[usize],
    foot: &Frame,
    target: &Vector3<f64>,
    q: &mut [f64],
) -> f64 {
    let at = |q: &[f64]| {
        let poses = robot.model.forward_kinematics(&robot.to_model_order(q));
        (poses[foot.body] * foot.pose).translation.vector
    };
    let limits: Vec<(f64, f64)> = chain.iter().map(|&i| joint_limits(robot, i)).collect();
    let h = 1e-6;
    for _ in 0..50 {
        let p = at(q);
        let e = target - p;
        if e.norm() < 2e-4 {
            break;
        }
        let mut jac = DMatrix::zeros(3, chain.len());
        for (k, &i) in chain.iter().enumerate() {
            let q0 = q[i];
            q[i] = q0 + h;
            jac.set_column(k, &((at(q) - p) / h));
            q[i] = q0;
        }
        let jt = jac.transpose();
        let a = &jac * &jt + DMatrix::identity(3, 3) * 1e-4;
        let Some(y) = a.lu().solve(&DVector::from_column_slice(e.as_slice())) else {
            break;
        };
        let dq = jt * y;
        for (k, &i) in chain.iter().enumerate() {
            q[i] = (q[i] + dq[k].clamp(-0.2, 0.2)).clamp(limits[k].0, limits[k].1);
        }
    }
    (target - at(q)).norm()
}

/// The rigid transform that best maps `from` onto `to` (least squares, Kabsch): the trunk pose
/// at which feet placed as in `from` (base frame) land where `to` (world) says.
pub fn fit_rigid(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Isometry3<f64> {
    let n = from.len() as f64;
    let cf = from.iter().sum::<Vector3<f64>>() / n;
    let ct = to.iter().sum::<Vector3<f64>>() / n;
    let mut hm = nalgebra::Matrix3::zeros();
    for (a, b) in from.iter().zip(to) {
        hm += (a - cf) * (b - ct).transpose();
    }
    let svd = hm.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let v = vt.transpose();
    let sign = (v * u.transpose()).determinant().signum();
    let r = v * nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, sign)) * u.transpose();
    let rot = nalgebra::UnitQuaternion::from_matrix(&r);
    Isometry3::from_parts(nalgebra::Translation3::from(ct - rot * cf), rot)
}

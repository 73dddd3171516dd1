//! One robot in one rapier world.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use super::convert::{
    pose_from_glam, pose_to_glam, rot_from_glam, vec_from_glam, vec_to_glam, x_onto,
};
use super::ground::insert_ground;
use super::shape::parry_shape;
use super::state::RobotState;
use crate::robot::{JointKind, Robot};
use crate::terrain::TileGeometry;

/// Physics settings (Isaac Lab values where they carry over).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Physics step [s] (200 Hz).
    pub dt: f64,
    /// Physics steps per control step (policy at 50 Hz).
    pub decimation: usize,
    pub solver_iterations: usize,
    pub gravity: f64,
    /// Ground friction; robot friction multiplies it (combine rule "multiply").
    pub ground_friction: f64,
    pub robot_friction: f64,
    /// Base speed beyond which the state counts as a physics failure [m/s].
    pub max_base_speed: f64,
    /// Contact force above which a collider counts as touching the ground [N].
    pub contact_force_threshold: f64,
    /// How the multibody's velocity-product forces are integrated. Not written when it is
    /// the default, so configs (and their hashes) from before the option stay the same.
    #[serde(skip_serializing_if = "CoriolisMode::is_default")]
    pub coriolis: CoriolisMode,
    /// The drives' damping taken at the step's end velocity (backward Euler, as PhysX's
    /// implicit drives do) instead of its start: each joint's `kd · dt` joins its armature
    /// in the mass matrix while the torque keeps its explicit `−kd · q̇`, which together are
    /// exactly the implicit damping force (inside the motor's torque–speed band, which clips
    /// the explicit torque only; the reported torque is that explicit one). The explicit
    /// damping is unstable wherever the arm's joints couple into a mode lighter than any one
    /// joint's inertia: with the arm held out ahead (SH_FLE 0.3, EL_FLE 0.6) the flexion
    /// joints settle into a two-step limit cycle, their velocities flipping ±1–2 rad/s every
    /// physics step and their torques ±50 N m, while the joints stand still
    /// (`sim-core/tests/standing.rs`); the shipped policy's arm was in it on 30 % of its
    /// evaluation's window steps (session 34).
    /// On by default since session 34 and then not written, so a config from before keeps
    /// its hash and gets the new physics; `false` restores the old.
    #[serde(skip_serializing_if = "is_true")]
    pub implicit_damping: bool,
}

fn is_true(b: &bool) -> bool {
    *b
}

/// How the robot's velocity-product forces (Coriolis, centrifugal, gyroscopic) enter a step
/// (our rapier patches 3 and 5, `Multibody::set_explicit_coriolis_below`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoriolisMode {
    /// Upstream rapier: linearised into a second, unsymmetric `M + dt·∂c/∂v` factorised every
    /// step, with an energy check that falls back to the explicit solve.
    SemiImplicit,
    /// Computed from the step's velocities and applied as forces, as MuJoCo's Euler
    /// integrator does: one symmetric mass matrix per step, assembled and factorised once,
    /// 1.6x fewer instructions per flat step (docs/RESULTS.md, session 11). Not the default
    /// because it is not stable for ALMA at 5 ms: with the arm chasing an IK solution under
    /// PD control its joints reached 38 rad/s and never settled (the semi-implicit step: 2-7
    /// rad/s, settled to 1 cm). Smooth motion matches the semi-implicit step (tested).
    Explicit,
    /// Explicit on the steps where the robot moves slowly (`dt · max|v| <`
    /// [`ADAPTIVE_EXPLICIT_BELOW`], the largest generalized speed), semi-implicit otherwise
    /// (rapier patch 5, `Multibody::set_explicit_coriolis_below`). Where the explicit one is
    /// unstable, the speeds are far above the threshold. The default.
    #[default]
    Adaptive,
}

/// `dt · max|v|` below which [`CoriolisMode::Adaptive`] steps explicitly: 2 rad/s or m/s at
/// dt = 5 ms, where the explicit and semi-implicit steps' matrices differ by about 1 % of the
/// inertia. Session 13 used upstream's "insignificant motion" threshold, 1e-3, which left
/// 17 % of the task's steps explicit; at 1e-2 it is 77 %, and every controller's evaluation
/// (policy and baselines, 256 flat commands) is unchanged or has fewer falls, while the
/// whirl of the always-explicit mode (38 rad/s, session 11) stays far above it
/// (docs/RESULTS.md, "Session 14" under Physics).
pub const ADAPTIVE_EXPLICIT_BELOW: f64 = 1.0e-2;

impl CoriolisMode {
    /// The threshold `Multibody::set_explicit_coriolis_below` takes for this mode.
    fn explicit_below(self) -> f32 {
        match self {
            Self::SemiImplicit => 0.0,
            Self::Explicit => f32::INFINITY,
            Self::Adaptive => ADAPTIVE_EXPLICIT_BELOW as f32,
        }
    }

    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt: 0.005,
            decimation: 4,
            solver_iterations: 1,
            gravity: 9.81,
            ground_friction: 1.0,
            robot_friction: 1.0,
            max_base_speed: 50.0,
            contact_force_threshold: 1.0,
            coriolis: CoriolisMode::default(),
            implicit_damping: true,
        }
    }
}

/// What happened during one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepReport {
    /// The state went non-finite, exploded or left the world; the env must be reset.
    pub failed: bool,
}

/// Marks a collider's role in its `user_data` so contact classification is one lookup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Foot(usize),
    Knee,
    Base,
    Other,
}

const GROUND_DATA: u128 = u128::MAX;

impl Role {
    fn encode(self) -> u128 {
        match self {
            Role::Foot(i) => i as u128,
            Role::Knee => 1 << 20,
            Role::Base => 2 << 20,
            Role::Other => 3 << 20,
        }
    }
    fn decode(d: u128) -> Role {
        match d {
            d if d < 1 << 20 => Role::Foot(d as usize),
            d if d == 1 << 20 => Role::Knee,
            d if d == 2 << 20 => Role::Base,
            _ => Role::Other,
        }
    }
}

/// Per actuated joint: where to read it and where to apply its torque.
#[derive(Clone, Debug)]
struct JointSlot {
    link: usize,
    child: RigidBodyHandle,
    parent: RigidBodyHandle,
    /// Joint axis in the child body frame.
    axis: Vector3<f64>,
    /// Index of the joint's coordinate in the multibody's generalized vectors.
    dof: usize,
    prismatic: bool,
}

pub struct RobotSim {
    pub config: PhysicsConfig,
    world: PhysicsWorld,
    bodies: Vec<RigidBodyHandle>,
    slots: Vec<JointSlot>,
    multibody: MultibodyIndex,
    ground: Vec<ColliderHandle>,
    ee: Option<(RigidBodyHandle, Isometry3<f64>)>,
    motors: Vec<crate::robot::DcMotor>,
    targets: Vec<f64>,
    /// The default stance: the targets a reset starts from (a zero action).
    default_targets: Vec<f64>,
    /// Set by `reset`: the next step skips the stale contacts of its first physics step.
    just_reset: bool,
    /// The base pose held fixed in the world (an evaluation ablation), re-taken at each reset.
    held_base: Option<Isometry3<f64>>,
    /// A force held on one body (world frame) during the coming control step, then cleared.
    external_force: Option<(usize, Vector3<f64>)>,
    /// Nominal mass properties per body, so added mass is always relative to the model.
    nominal_mass: Vec<MassProperties>,
    state: RobotState,
    /// Physics steps taken, and those of them with explicit velocity-product forces
    /// ([`CoriolisMode`]).
    physics_steps: u64,
    explicit_coriolis_steps: u64,
}

const ROBOT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;

impl RobotSim {
    /// Builds the world: ground colliders and the robot as a floating-base multibody standing at
    /// its default joint positions with the base at `base_pose`.
    pub fn new(
        robot: &Robot,
        ground: &TileGeometry,
        config: PhysicsConfig,
        base_pose: Isometry3<f64>,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -config.gravity as f32);
        let ip = &mut world.integration_parameters;
        ip.dt = config.dt as f32;
        ip.num_solver_iterations = config.solver_iterations.max(1);

        let ground_handles = insert_ground(
            &mut world,
            ground,
            InteractionGroups::new(GROUND_GROUP, ROBOT_GROUP, InteractionTestMode::And),
            config.ground_friction as f32,
            GROUND_DATA,
        );

        let model = &robot.model;
        let q0 = robot.to_model_order(&robot.default_positions());
        let poses = model.forward_kinematics(&q0);

        let foot_links: Vec<&str> = robot.config.feet.iter().map(String::as_str).collect();
        let knee_links: Vec<&str> = robot.config.knees.iter().map(String::as_str).collect();
        let robot_groups =
            InteractionGroups::new(ROBOT_GROUP, GROUND_GROUP, InteractionTestMode::And);

        let mut bodies = Vec::with_capacity(model.bodies.len());
        let mut nominal_mass = Vec::with_capacity(model.bodies.len());
        for (bi, body) in model.bodies.iter().enumerate() {
            let m = &body.mass;
            let inertia = rapier3d::math::Matrix::from_cols_array(&[
                m.inertia[(0, 0)] as f32,
                m.inertia[(1, 0)] as f32,
                m.inertia[(2, 0)] as f32,
                m.inertia[(0, 1)] as f32,
                m.inertia[(1, 1)] as f32,
                m.inertia[(2, 1)] as f32,
                m.inertia[(0, 2)] as f32,
                m.inertia[(1, 2)] as f32,
                m.inertia[(2, 2)] as f32,
            ]);
            let props =
                MassProperties::with_inertia_matrix(vec_to_glam(&m.com), m.mass as f32, inertia);
            nominal_mass.push(props);
            let rb = RigidBodyBuilder::dynamic()
                .pose(pose_to_glam(&(base_pose * poses[bi])))
                .additional_mass_properties(props)
                .can_sleep(false)
                .build();
            let handle = world.insert_body(rb);
            for c in &body.colliders {
                let role = if let Some(i) = foot_links.iter().position(|l| *l == c.link) {
                    Role::Foot(i)
                } else if knee_links.contains(&c.link.as_str()) {
                    Role::Knee
                } else if bi == 0 {
                    Role::Base
                } else {
                    Role::Other
                };
                let (shape, pose) = parry_shape(&c.shape, &c.pose);
                let col = ColliderBuilder::new(shape)
                    .position(pose_to_glam(&pose))
                    .density(0.0)
                    .friction(config.robot_friction as f32)
                    .friction_combine_rule(CoefficientCombineRule::Multiply)
                    .restitution(0.0)
                    .collision_groups(robot_groups)
                    .user_data(role.encode())
                    .build();
                world.insert_collider(col, Some(handle));
            }
            bodies.push(handle);
        }

        for joint in &model.joints {
            let frame2 = x_onto(&joint.axis);
            let frame1 = joint.origin * frame2;
            let locked = match joint.kind {
                JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
                _ => JointAxesMask::LOCKED_REVOLUTE_AXES,
            };
            let mut b = GenericJointBuilder::new(locked)
                .local_frame1(pose_to_glam(&frame1))
                .local_frame2(pose_to_glam(&Isometry3::from_parts(
                    Default::default(),
                    frame2,
                )));
            let axis = if joint.kind == JointKind::Prismatic {
                JointAxis::LinX
            } else {
                JointAxis::AngX
            };
            // Limits wider than a full turn are no limits (ANYmal's ±3π HFE/KFE).
            if joint.is_limited() && joint.upper - joint.lower < 2.0 * std::f64::consts::PI {
                b = b.limits(axis, [joint.lower as f32, joint.upper as f32]);
            }
            world
                .insert_multibody_joint(bodies[joint.parent], bodies[joint.child], b.build())
                .expect("a tree of joints always forms a multibody");
        }

        let link_of = |h: RigidBodyHandle| {
            world
                .multibody_joints
                .rigid_body_link(h)
                .copied()
                .expect("body is in the multibody")
        };
        let multibody = link_of(bodies[0]).multibody;
        let mut slots = Vec::with_capacity(robot.joints.len());
        for aj in &robot.joints {
            let j = &model.joints[aj.model_joint];
            let link = link_of(bodies[j.child]).id;
            slots.push(JointSlot {
                link,
                child: bodies[j.child],
                parent: bodies[j.parent],
                axis: j.axis.into_inner(),
                dof: 0,
                prismatic: j.kind == JointKind::Prismatic,
            });
        }
        {
            let mb = world
                .multibody_joints
                .get_multibody_mut(multibody)
                .expect("multibody exists");
            for (slot, aj) in slots.iter_mut().zip(&robot.joints) {
                slot.dof = mb.link(slot.link).expect("link exists").assembly_id();
                let implicit = if config.implicit_damping {
                    aj.motor.kd * config.dt
                } else {
                    0.0
                };
                mb.armature_mut()[slot.dof] = (aj.motor.armature + implicit) as f32;
            }
            mb.set_explicit_coriolis_below(config.coriolis.explicit_below());
        }

        let ee = robot.config.ee_link.as_ref().map(|l| {
            let f = model.frame(l).expect("validated by Robot::new");
            (bodies[f.body], f.pose)
        });
        let n = robot.joints.len();
        let mut sim = Self {
            config,
            world,
            bodies,
            slots,
            multibody,
            ground: ground_handles,
            ee,
            motors: robot.joints.iter().map(|j| j.motor.clone()).collect(),
            targets: robot.default_positions(),
            default_targets: robot.default_positions(),
            external_force: None,
            just_reset: true,
            held_base: None,
            nominal_mass,
            physics_steps: 0,
            explicit_coriolis_steps: 0,
            state: RobotState::new(n, robot.feet.len()),
        };
        sim.set_joint_state(&robot.default_positions(), &vec![0.0; n]);
        sim.refresh_state();
        sim
    }

    pub fn state(&self) -> &RobotState {
        &self.state
    }

    pub fn num_joints(&self) -> usize {
        self.slots.len()
    }

    pub fn ground_colliders(&self) -> &[ColliderHandle] {
        &self.ground
    }

    /// Sets the joint position targets the PD controllers track (policy order).
    pub fn set_targets(&mut self, q_target: &[f64]) {
        self.targets.copy_from_slice(q_target);
    }

    /// Advances one control step (`decimation` physics steps), refreshing the sensed state.
    pub fn step(&mut self) -> StepReport {
        if !self.targets.iter().all(|t| t.is_finite()) {
            return StepReport { failed: true };
        }
        self.state.knee_contact = false;
        self.state.base_contact = false;
        self.state.other_contact = false;
        for k in 0..self.config.decimation {
            self.physics_step();
            self.read_joints();
            // The first physics step after a teleport still reports the previous pose's
            // contact manifolds (rapier keeps them until its next narrow-phase pass), so a
            // reset robot's contacts are read from the second step on.
            if !(self.just_reset && k == 0) {
                self.read_contacts();
            }
        }
        self.just_reset = false;
        self.refresh_state();
        StepReport {
            failed: !self.healthy(),
        }
    }

    fn physics_step(&mut self) {
        for &h in &self.bodies {
            let rb = &mut self.world.bodies[h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
        if let Some((body, f)) = self.external_force {
            self.world.bodies[self.bodies[body]].add_force(vec_to_glam(&f), false);
        }
        for (i, slot) in self.slots.iter().enumerate() {
            let tau = self.motors[i].torque(self.targets[i], self.state.q[i], self.state.qd[i]);
            self.state.tau[i] = tau;
            let child_rot = self.world.bodies[slot.child].rotation();
            let dir = child_rot * vec_to_glam(&slot.axis);
            let value = dir * tau as f32;
            // Equal and opposite: the joint torque acts on the child and reacts on the parent,
            // so it maps onto exactly this joint's generalized force.
            if slot.prismatic {
                let at = self.world.bodies[slot.child].center_of_mass();
                self.world.bodies[slot.child].add_force(value, false);
                self.world.bodies[slot.parent].add_force_at_point(-value, at, false);
            } else {
                self.world.bodies[slot.child].add_torque(value, false);
                self.world.bodies[slot.parent].add_torque(-value, false);
            }
        }
        self.world.step();
        self.physics_steps += 1;
        let explicit = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .is_some_and(|mb| mb.last_step_explicit_coriolis());
        self.explicit_coriolis_steps += explicit as u64;
        if let Some(pose) = self.held_base {
            self.place_base(&pose);
        }
    }

    /// Holds the base at its current pose (and at each reset's pose) with zero velocity, so
    /// only the joints move: the "base held" ablation of whole-body motion. The legs still
    /// touch the ground but cannot move the base.
    pub fn set_hold_base(&mut self, hold: bool) {
        self.held_base = hold.then(|| self.body_pose(0));
    }

    /// (physics steps taken, those with explicit velocity-product forces): how often
    /// [`CoriolisMode::Adaptive`] took the cheaper step.
    pub fn coriolis_steps(&self) -> (u64, u64) {
        (self.physics_steps, self.explicit_coriolis_steps)
    }

    pub fn holds_base(&self) -> bool {
        self.held_base.is_some()
    }

    /// Puts the floating base at `pose` with zero velocity, joints unchanged.
    fn place_base(&mut self, pose: &Isometry3<f64>) {
        let root = self.bodies[0];
        self.world.bodies[root].set_position(pose_to_glam(pose), true);
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody exists");
        // The free root joint's six coordinates come first in the generalized velocity.
        mb.generalized_velocity_mut().rows_mut(0, 6).fill(0.0);
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        let rb = &mut self.world.bodies[root];
        rb.set_linvel(Vector::ZERO, false);
        rb.set_angvel(Vector::ZERO, false);
    }

    fn read_joints(&mut self) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("multibody exists");
        let vel = mb.generalized_velocity();
        for (i, slot) in self.slots.iter().enumerate() {
            let link = mb.link(slot.link).expect("link exists");
            let c = link.joint().coords();
            self.state.q[i] = if slot.prismatic { c[0] } else { c[3] } as f64;
            self.state.qd[i] = vel[slot.dof] as f64;
        }
    }

    fn read_contacts(&mut self) {
        let inv_dt = 1.0 / self.config.dt;
        let threshold = self.config.contact_force_threshold;
        self.state.foot_force.iter_mut().for_each(|f| *f = 0.0);
        for pair in self.world.narrow_phase.contact_pairs() {
            // A contact counts when the solver pushed through it this step (Isaac Lab's contact
            // sensors use the same > 1 N rule). Manifolds alone are not enough: right after a
            // teleport they still hold the contacts of the previous pose.
            let force = pair.total_impulse_magnitude() as f64 * inv_dt;
            if force <= threshold {
                continue;
            }
            let (d1, d2) = (
                self.world.colliders[pair.collider1].user_data,
                self.world.colliders[pair.collider2].user_data,
            );
            let robot = if d1 == GROUND_DATA { d2 } else { d1 };
            match Role::decode(robot) {
                Role::Foot(i) => {
                    self.state.foot_force[i] += pair.total_impulse().length() as f64 * inv_dt;
                }
                Role::Knee => self.state.knee_contact = true,
                Role::Base => self.state.base_contact = true,
                Role::Other => self.state.other_contact = true,
            }
        }
    }

    fn refresh_state(&mut self) {
        self.read_joints();
        let base = &self.world.bodies[self.bodies[0]];
        let rot = rot_from_glam(*base.rotation());
        let s = &mut self.state;
        s.base_pos = vec_from_glam(base.translation());
        s.base_rot = rot;
        let inv = rot.inverse();
        // rapier's linvel is the centre-of-mass velocity; the base frame origin's velocity is
        // what an IMU-based estimator reports, so shift it with ω × r.
        let w = vec_from_glam(base.angvel());
        let com = vec_from_glam(base.center_of_mass());
        let v_origin = vec_from_glam(base.linvel()) + w.cross(&(s.base_pos - com));
        s.base_lin_vel = inv * v_origin;
        s.base_ang_vel = inv * w;
        s.projected_gravity = inv * -Vector3::z();
        if let Some((h, pose)) = self.ee {
            s.ee_pose = pose_from_glam(self.world.bodies[h].position()) * pose;
        }
    }

    fn healthy(&self) -> bool {
        let s = &self.state;
        s.is_finite()
            && s.base_lin_vel.norm() < self.config.max_base_speed
            && s.base_pos.z > -10.0
            && s.base_pos.z < 100.0
    }

    /// Teleports the robot: base pose, zero base velocity, joint positions/velocities (policy
    /// order). Targets return to the default stance, what a zero action commands.
    pub fn reset(&mut self, base_pose: &Isometry3<f64>, q: &[f64], qd: &[f64]) {
        let root = self.bodies[0];
        self.world.bodies[root].set_position(pose_to_glam(base_pose), true);
        self.set_joint_state(q, qd);
        self.targets.copy_from_slice(&self.default_targets);
        self.just_reset = true;
        if self.held_base.is_some() {
            self.held_base = Some(*base_pose);
        }
        self.state.tau.iter_mut().for_each(|t| *t = 0.0);
        self.refresh_state();
    }

    fn set_joint_state(&mut self, q: &[f64], qd: &[f64]) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody exists");
        for (i, slot) in self.slots.iter().enumerate() {
            let link = mb.link_mut(slot.link).expect("link exists");
            let c = link.joint.coords();
            let current = if slot.prismatic { c[0] } else { c[3] };
            link.joint.apply_displacement(&[q[i] as f32 - current]);
        }
        let mut vel = mb.generalized_velocity_mut();
        vel.fill(0.0);
        for (i, slot) in self.slots.iter().enumerate() {
            vel[slot.dof] = qd[i] as f32;
        }
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        for &h in &self.bodies {
            let rb = &mut self.world.bodies[h];
            rb.set_linvel(Vector::ZERO, false);
            rb.set_angvel(Vector::ZERO, false);
        }
        self.state.q.copy_from_slice(q);
        self.state.qd.copy_from_slice(qd);
    }

    /// Replaces the ground with another tile's (curriculum moves); the robot is untouched.
    pub fn set_ground(&mut self, tile: &TileGeometry) {
        for h in self.ground.drain(..) {
            self.world.remove_collider(h);
        }
        self.ground = insert_ground(
            &mut self.world,
            tile,
            InteractionGroups::new(GROUND_GROUP, ROBOT_GROUP, InteractionTestMode::And),
            self.config.ground_friction as f32,
            GROUND_DATA,
        );
    }

    /// Holds `force` (world frame, N) on model body `body` for the next control step.
    pub fn apply_force_next_step(&mut self, body: usize, force: Vector3<f64>) {
        self.external_force = Some((body, force));
    }

    /// Sets the mass added to model body `body` (e.g. a payload at the end effector); its
    /// inertia scales by the mass ratio and its centre of mass stays put. 0 restores the model.
    pub fn set_added_mass(&mut self, body: usize, added: f64) {
        let p = self.nominal_mass[body];
        let scale = ((p.mass() as f64 + added) / p.mass() as f64) as f32;
        let scaled = MassProperties::with_principal_inertia_frame(
            p.local_com,
            p.mass() * scale,
            p.principal_inertia() * scale,
            p.principal_inertia_local_frame,
        );
        self.world.bodies[self.bodies[body]].set_additional_mass_properties(scaled, true);
    }

    /// Adds a velocity to the base (a push), in the world frame.
    pub fn push_base(&mut self, dv: Vector3<f64>) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody exists");
        let mut vel = mb.generalized_velocity_mut();
        for k in 0..3 {
            vel[k] += dv[k] as f32;
        }
    }

    /// Total mass of the robot as simulated [kg].
    pub fn total_mass(&self) -> f64 {
        self.bodies
            .iter()
            .map(|&h| self.world.bodies[h].mass() as f64)
            .sum()
    }

    /// World pose of a model body.
    pub fn body_pose(&self, body: usize) -> Isometry3<f64> {
        pose_from_glam(self.world.bodies[self.bodies[body]].position())
    }

    #[doc(hidden)]
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    /// The joint-space inverse inertia diag(M⁻¹) as rapier assembles it, next to the same from
    /// a dense M = Σᵢ Jᵢᵀ·Mᵢ·Jᵢ + armature computed here from the links' Jacobians and mass
    /// properties: checks the branch-sparse mass-matrix assembly of the patched rapier
    /// (`third_party/rapier3d`, see its PATCHES.md) against the textbook formula. The third
    /// value says whether rapier solved with its tree factorisation (not the dense fallback).
    #[doc(hidden)]
    pub fn inverse_inertia_check(&mut self) -> (Vec<f64>, Vec<f64>, bool) {
        use rapier3d::na::{DMatrix, Matrix6};
        let world = &mut self.world;
        let mb = world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody exists");
        let from_rapier = mb.dof_inverse_inertia(&world.bodies);
        let tree = mb.inv_augmented_mass().is_tree();
        let n = mb.ndofs();
        let mut m = DMatrix::<f32>::zeros(n, n);
        for (i, link) in mb.links().enumerate() {
            let props = world.bodies[link.rigid_body_handle()].mass_properties();
            let mass = props.effective_mass();
            let inertia = props.effective_angular_inertia();
            let mut spatial = Matrix6::<f32>::zeros();
            spatial[(0, 0)] = mass.x;
            spatial[(1, 1)] = mass.y;
            spatial[(2, 2)] = mass.z;
            let sym = [
                [inertia.m11, inertia.m12, inertia.m13],
                [inertia.m12, inertia.m22, inertia.m23],
                [inertia.m13, inertia.m23, inertia.m33],
            ];
            for (r, row) in sym.iter().enumerate() {
                for (c, v) in row.iter().enumerate() {
                    spatial[(3 + r, 3 + c)] = *v;
                }
            }
            let j = mb.body_jacobian(i);
            m += j.transpose() * spatial * j;
        }
        for k in 0..n {
            m[(k, k)] += mb.armature()[k];
        }
        let inv = m
            .try_inverse()
            .expect("the mass matrix is positive definite");
        let dense = (0..n).map(|k| inv[(k, k)] as f64).collect();
        (from_rapier.iter().map(|&x| x as f64).collect(), dense, tree)
    }
}

//! [`Policy`]: a loaded, validated bundle with its preallocated buffers.
use std::cell::RefCell;
use std::collections::HashSet;
use std::path::Path;

use crate::error::{LoadError, StateError};
use crate::manifest::{invalid, target_max_rates, Manifest};
use crate::mlp::{Activation, Network, Scratch};
use crate::observation::{keypoint_offsets, ObsGroup, ObsSpec, RobotState};

/// What the caller knows about its robot; every `Some` field is checked at load.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Expectations {
    /// Robot name (`manifest.robot`).
    pub robot: Option<String>,
    /// The robot's actuated joints in the order its joint vectors use; must equal the bundle's
    /// `joint_names` exactly (count and order).
    pub joint_names: Option<Vec<String>>,
    /// Control rate the caller will run the policy at [Hz] (compared to 1e-6 relative).
    pub policy_rate_hz: Option<f64>,
}

/// Counters since load.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// `act` calls.
    pub steps: u64,
    /// Observation entries that were non-finite and written as 0.
    pub sanitized_observations: u64,
    /// Network outputs that were non-finite and replaced by 0 (as training does).
    pub non_finite_actions: u64,
}

/// A deployment policy: bundle manifest, network, and the buffers one control step needs.
///
/// `act` allocates nothing. The type is `Send` but not `Sync` (`forward(&self)` uses interior
/// scratch buffers); clone it for another thread.
#[derive(Clone, Debug)]
pub struct Policy {
    manifest: Manifest,
    network: Network,
    obs_spec: ObsSpec,
    /// Per joint (a single manifest value is broadcast).
    action_scale: Vec<f64>,
    action_clip: f64,
    /// Target-velocity actions: each joint's largest target change per step [rad]
    /// (`extra.target_max_rate / policy_rate_hz`) and the limits targets are kept within.
    velocity: Option<PerJoint>,
    scratch: RefCell<Scratch>,
    obs: Vec<f32>,
    raw: Vec<f32>,
    action: Vec<f64>,
    targets: Vec<f64>,
    stats: Stats,
}

impl Policy {
    /// Loads `dir/manifest.json` and the weights it names, refusing anything inconsistent.
    pub fn load(dir: impl AsRef<Path>) -> Result<Policy, LoadError> {
        Self::load_checked(dir, &Expectations::default())
    }

    /// [`Policy::load`], then checks the bundle against what the caller's robot is.
    pub fn load_checked(dir: impl AsRef<Path>, expect: &Expectations) -> Result<Policy, LoadError> {
        let dir = dir.as_ref();
        let manifest = Manifest::read(&dir.join("manifest.json"))?;
        let w = &manifest.files.weights;
        let plain = Path::new(w)
            .file_name()
            .is_some_and(|f| f == std::ffi::OsStr::new(w));
        if !plain {
            return Err(invalid(
                "files.weights",
                format!("must be a file name inside the bundle, got {w:?}"),
            ));
        }
        let path = dir.join(w);
        let bytes = std::fs::read(&path).map_err(|source| LoadError::Io {
            path: path.clone(),
            source,
        })?;
        Self::from_parts(manifest, &bytes, &path, expect)
    }

    /// Builds a policy from a parsed manifest and safetensors bytes (`weights_path` only names
    /// the source in errors).
    pub fn from_parts(
        manifest: Manifest,
        weights: &[u8],
        weights_path: &Path,
        expect: &Expectations,
    ) -> Result<Policy, LoadError> {
        let checked = check_manifest(&manifest)?;
        check_expectations(&manifest, expect)?;
        let net = &manifest.network;
        let mut dims = vec![net.obs_dim];
        dims.extend(&net.hidden_dims);
        dims.push(net.action_dim);
        let network = Network::from_safetensors(
            weights,
            weights_path,
            &dims,
            checked.activation,
            net.obs_normalization_eps,
        )?;
        let n = net.action_dim;
        let action_scale = if manifest.action_scale.len() == 1 {
            vec![manifest.action_scale[0]; n]
        } else {
            manifest.action_scale.clone()
        };
        let obs_spec = ObsSpec {
            layout: checked.layout,
            default_q: manifest.default_joint_positions.clone(),
            offsets: keypoint_offsets(checked.cube_side),
            near_scale: checked.near_scale,
        };
        let scratch = RefCell::new(network.scratch());
        Ok(Policy {
            obs: vec![0.0; net.obs_dim],
            raw: vec![0.0; n],
            action: vec![0.0; n],
            targets: manifest.default_joint_positions.clone(),
            action_scale,
            action_clip: checked.action_clip,
            velocity: checked.velocity.map(|(rates, limits)| {
                let steps = rates.iter().map(|r| r / manifest.policy_rate_hz).collect();
                (steps, limits)
            }),
            scratch,
            obs_spec,
            network,
            manifest,
            stats: Stats::default(),
        })
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    pub fn network(&self) -> &Network {
        &self.network
    }

    pub fn obs_dim(&self) -> usize {
        self.network.obs_dim()
    }

    pub fn action_dim(&self) -> usize {
        self.network.action_dim()
    }

    /// Joint order of every joint vector (state, actions, targets).
    pub fn joint_names(&self) -> &[String] {
        &self.manifest.joint_names
    }

    pub fn default_joint_positions(&self) -> &[f64] {
        &self.manifest.default_joint_positions
    }

    pub fn policy_rate_hz(&self) -> f64 {
        self.manifest.policy_rate_hz
    }

    /// PD gains the joint controllers must apply to the targets.
    pub fn stiffness(&self) -> &[f64] {
        &self.manifest.stiffness
    }

    pub fn damping(&self) -> &[f64] {
        &self.manifest.damping
    }

    /// The resolved observation layout, in order.
    pub fn layout(&self) -> &[(ObsGroup, usize)] {
        &self.obs_spec.layout
    }

    pub fn action_scale(&self) -> &[f64] {
        &self.action_scale
    }

    pub fn action_clip(&self) -> f64 {
        self.action_clip
    }

    /// A state with this policy's joint count, to refill in place each step.
    pub fn new_state(&self) -> RobotState {
        RobotState::new(self.action_dim())
    }

    /// Writes the policy observation for `state` and the previous (clipped, unscaled) action
    /// into `out` (length [`Policy::obs_dim`]), exactly as training builds it. Returns how many
    /// entries were non-finite and written as 0.
    ///
    /// # Panics
    /// If `out`, `prev_action` or the state's joint vectors have the wrong length.
    pub fn observation(&self, state: &RobotState, prev_action: &[f64], out: &mut [f32]) -> usize {
        self.obs_spec.build(state, prev_action, out)
    }

    /// The raw network output (Gaussian mean, before clipping and scaling) for `obs`.
    ///
    /// # Panics
    /// If `obs` or `out` have the wrong length.
    pub fn forward(&self, obs: &[f32], out: &mut [f32]) {
        self.network
            .forward_with(obs, out, &mut self.scratch.borrow_mut());
    }

    /// One control step: observation (with the action this policy returned last), network,
    /// `q_target = q_default + action_scale · clip(a, ±action_clip)`, or for a target-velocity
    /// bundle (`extra.target_max_rate`) `q_target += target_max_rate / policy_rate_hz · clip(a,
    /// ±1)` within `extra.joint_position_limits`. Non-finite network
    /// outputs become 0 and non-finite observation entries 0, as in training (see [`Stats`]).
    /// Returns the joint position targets in [`Policy::joint_names`] order.
    ///
    /// # Panics
    /// If the state's joint vectors have the wrong length ([`Policy::try_act`] checks instead).
    pub fn act(&mut self, state: &RobotState) -> &[f64] {
        let bad = self.obs_spec.build(state, &self.action, &mut self.obs);
        self.network
            .forward_with(&self.obs, &mut self.raw, self.scratch.get_mut());
        for i in 0..self.raw.len() {
            let r = self.raw[i];
            let a = if r.is_finite() {
                r as f64
            } else {
                self.stats.non_finite_actions += 1;
                0.0
            };
            let (scale, q0) = (self.action_scale[i], self.obs_spec.default_q[i]);
            match &self.velocity {
                None => {
                    self.action[i] = a.clamp(-self.action_clip, self.action_clip);
                    self.targets[i] = scale * self.action[i] + q0;
                }
                // As the training env: the output is the target's speed, a fraction of the
                // bound; the next observation sees the applied target.
                Some((steps, limits)) => {
                    let (lo, hi) = limits[i];
                    let m = steps[i];
                    self.targets[i] = (self.targets[i] + m * a.clamp(-1.0, 1.0)).clamp(lo, hi);
                    self.action[i] = (self.targets[i] - q0) / scale;
                }
            }
        }
        self.stats.steps += 1;
        self.stats.sanitized_observations += bad as u64;
        &self.targets
    }

    /// [`Policy::act`] for a state that passes [`RobotState::validate`]; otherwise nothing
    /// changes and the error names the field.
    pub fn try_act(&mut self, state: &RobotState) -> Result<&[f64], StateError> {
        state.validate(self.action_dim())?;
        Ok(self.act(state))
    }

    /// Start of an episode: the previous action is zero again (as after a reset in training)
    /// and the targets are the default stance.
    pub fn reset(&mut self) {
        self.action.iter_mut().for_each(|a| *a = 0.0);
        self.raw.iter_mut().for_each(|a| *a = 0.0);
        self.targets
            .copy_from_slice(&self.manifest.default_joint_positions);
    }

    /// The clipped, unscaled action of the last `act`, the next observation's `prev_actions`
    /// (for a target-velocity bundle, the applied target in position-action units).
    pub fn last_action(&self) -> &[f64] {
        &self.action
    }

    /// The raw network output of the last `act`.
    pub fn last_output(&self) -> &[f32] {
        &self.raw
    }

    /// The observation the last `act` fed the network.
    pub fn last_observation(&self) -> &[f32] {
        &self.obs
    }

    /// The joint targets of the last `act` (the default stance before the first).
    pub fn last_targets(&self) -> &[f64] {
        &self.targets
    }

    pub fn stats(&self) -> Stats {
        self.stats
    }
}

/// Target-velocity actions, per joint: a rate bound (rad/s in [`Checked`], rad per control
/// step in [`Policy`]) and the `[lower, upper]` limits the targets stay within.
type PerJoint = (Vec<f64>, Vec<(f64, f64)>);

struct Checked {
    layout: Vec<(ObsGroup, usize)>,
    activation: Activation,
    action_clip: f64,
    cube_side: f64,
    near_scale: f64,
    velocity: Option<PerJoint>,
}

/// A length [m] from `extra.key`: finite and positive (or zero, with `zero_ok`); required when
/// the layout has `group` (`needed`), 0 when absent otherwise.
fn length_extra(
    m: &Manifest,
    key: &str,
    needed: bool,
    group: &str,
    zero_ok: bool,
) -> Result<f64, LoadError> {
    let field = format!("extra.{key}");
    match m.extra_f64(key)? {
        Some(s) if s.is_finite() && (s > 0.0 || (zero_ok && s == 0.0)) => Ok(s),
        Some(s) => {
            let bound = if zero_ok { "≥ 0" } else { "> 0" };
            Err(invalid(
                field,
                format!("must be finite and {bound} [m], got {s}"),
            ))
        }
        None if needed => Err(invalid(field, format!("missing (the layout has {group})"))),
        None => Ok(0.0),
    }
}

fn finite_all(field: &str, v: &[f64]) -> Result<(), LoadError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(field, format!("entry {i} is not finite"))),
        None => Ok(()),
    }
}

/// `extra.joint_position_limits`: one `[lower, upper]` per joint, `null` for no bound.
fn position_limits(m: &Manifest, n: usize) -> Result<Vec<(f64, f64)>, LoadError> {
    const FIELD: &str = "extra.joint_position_limits";
    let v = m
        .extra
        .get("joint_position_limits")
        .ok_or_else(|| invalid(FIELD, "missing (a target-velocity bundle needs it)"))?;
    let rows = v.as_array().filter(|r| r.len() == n).ok_or_else(|| {
        invalid(
            FIELD,
            format!("must be an array of {n} [lower, upper] pairs"),
        )
    })?;
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let bound = |k: usize, none: f64| match r.get(k) {
                Some(serde_json::Value::Null) => Some(none),
                Some(x) => x.as_f64().filter(|x| x.is_finite()),
                None => None,
            };
            match (
                r.as_array().map(|a| a.len()),
                bound(0, f64::NEG_INFINITY),
                bound(1, f64::INFINITY),
            ) {
                (Some(2), Some(lo), Some(hi)) if lo <= hi => Ok((lo, hi)),
                _ => Err(invalid(
                    format!("{FIELD}[{i}]"),
                    format!(
                        "must be [lower, upper] with lower <= upper (null: unbounded), got {r}"
                    ),
                )),
            }
        })
        .collect()
}

/// Everything checkable from the manifest alone.
fn check_manifest(m: &Manifest) -> Result<Checked, LoadError> {
    let net = &m.network;
    let n = net.action_dim;
    if net.obs_dim == 0 || n == 0 {
        return Err(invalid(
            "network",
            format!(
                "obs_dim ({}) and action_dim ({n}) must be positive",
                net.obs_dim
            ),
        ));
    }
    if let Some(i) = net.hidden_dims.iter().position(|&d| d == 0) {
        return Err(invalid(format!("network.hidden_dims[{i}]"), "is 0"));
    }
    let activation = Activation::from_name(&net.activation)
        .ok_or_else(|| LoadError::UnknownActivation(net.activation.clone()))?;
    if let Some(eps) = net.obs_normalization_eps {
        if !(eps.is_finite() && eps >= 0.0) {
            return Err(invalid(
                "network.obs_normalization_eps",
                format!("must be finite and ≥ 0, got {eps}"),
            ));
        }
    }
    for (field, len) in [
        ("joint_names", m.joint_names.len()),
        ("default_joint_positions", m.default_joint_positions.len()),
        ("stiffness", m.stiffness.len()),
        ("damping", m.damping.len()),
    ] {
        if len != n {
            return Err(invalid(
                field,
                format!("has {len} entries, the network has {n} actions"),
            ));
        }
    }
    let mut seen = HashSet::new();
    if let Some(dup) = m.joint_names.iter().find(|j| !seen.insert(j.as_str())) {
        return Err(invalid("joint_names", format!("{dup:?} appears twice")));
    }
    if !(m.action_scale.len() == 1 || m.action_scale.len() == n) {
        return Err(invalid(
            "action_scale",
            format!("must have 1 or {n} entries, has {}", m.action_scale.len()),
        ));
    }
    finite_all("default_joint_positions", &m.default_joint_positions)?;
    finite_all("action_scale", &m.action_scale)?;
    // Training refuses a scale <= 0; here it would divide the previous-action input by zero.
    if let Some(s) = m.action_scale.iter().find(|&&s| s <= 0.0) {
        return Err(invalid("action_scale", format!("must be > 0, has {s}")));
    }
    finite_all("stiffness", &m.stiffness)?;
    finite_all("damping", &m.damping)?;
    if !(m.policy_rate_hz.is_finite() && m.policy_rate_hz > 0.0) {
        return Err(invalid(
            "policy_rate_hz",
            format!("must be > 0, got {}", m.policy_rate_hz),
        ));
    }

    // Observation layout: every group known, once, with its size; sizes sum to obs_dim.
    let mut layout = Vec::with_capacity(m.observation_layout.len());
    for (index, g) in m.observation_layout.iter().enumerate() {
        let group = match ObsGroup::from_name(&g.name) {
            Some(group) => group,
            None if ObsGroup::PRIVILEGED_NAMES.contains(&g.name.as_str()) => {
                return Err(LoadError::PrivilegedObsGroup {
                    name: g.name.clone(),
                })
            }
            None => {
                return Err(LoadError::UnknownObsGroup {
                    index,
                    name: g.name.clone(),
                })
            }
        };
        if layout.iter().any(|&(h, _)| h == group) {
            return Err(LoadError::DuplicateObsGroup {
                name: g.name.clone(),
            });
        }
        let expected = group.size(n);
        if g.size != expected {
            return Err(LoadError::ObsGroupSize {
                name: g.name.clone(),
                expected,
                found: g.size,
            });
        }
        layout.push((group, g.size));
    }
    let layout_sum: usize = layout.iter().map(|g| g.1).sum();
    if layout_sum != net.obs_dim {
        return Err(LoadError::LayoutDimMismatch {
            layout_sum,
            obs_dim: net.obs_dim,
        });
    }

    let action_clip = m
        .extra_f64("action_clip")?
        .ok_or_else(|| invalid("extra.action_clip", "missing"))?;
    if action_clip.is_nan() || action_clip <= 0.0 {
        return Err(invalid(
            "extra.action_clip",
            format!("must be > 0, got {action_clip}"),
        ));
    }
    let uses_keypoints = layout
        .iter()
        .any(|g| matches!(g.0, ObsGroup::KeypointError | ObsGroup::KeypointErrorNear));
    let cube_side = length_extra(
        m,
        "keypoint_cube_side",
        uses_keypoints,
        "keypoint_error",
        true,
    )?;
    let uses_near = layout.iter().any(|g| g.0 == ObsGroup::KeypointErrorNear);
    let near_scale = length_extra(
        m,
        "near_keypoint_scale",
        uses_near,
        "keypoint_error_near",
        false,
    )?;
    let velocity = match target_max_rates(&m.extra, n)? {
        None => None,
        Some(rates) => Some((rates, position_limits(m, n)?)),
    };
    Ok(Checked {
        layout,
        activation,
        action_clip,
        cube_side,
        near_scale,
        velocity,
    })
}

fn check_expectations(m: &Manifest, e: &Expectations) -> Result<(), LoadError> {
    if let Some(robot) = &e.robot {
        if *robot != m.robot {
            return Err(LoadError::RobotMismatch {
                expected: robot.clone(),
                found: m.robot.clone(),
            });
        }
    }
    if let Some(names) = &e.joint_names {
        if names.len() != m.joint_names.len() {
            return Err(LoadError::JointCountMismatch {
                expected: names.len(),
                found: m.joint_names.len(),
            });
        }
        if let Some(index) = names.iter().zip(&m.joint_names).position(|(a, b)| a != b) {
            return Err(LoadError::JointOrderMismatch {
                index,
                expected: names[index].clone(),
                found: m.joint_names[index].clone(),
            });
        }
    }
    if let Some(hz) = e.policy_rate_hz {
        let same = (hz - m.policy_rate_hz).abs() <= 1e-6 * hz.abs();
        if !same {
            return Err(LoadError::PolicyRateMismatch {
                expected: hz,
                found: m.policy_rate_hz,
            });
        }
    }
    Ok(())
}

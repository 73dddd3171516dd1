//! The robot config file (TOML next to the URDF): which joints form which group, the
//! end-effector frame, feet and knees, the default stance and the actuator models. None of this
//! lives in code so that another robot is a new file, not a patch.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::actuator::DcMotor;
use super::error::{ModelError, Result};
use super::model::RobotModel;
use super::urdf::load_urdf_file;

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    /// URDF path, relative to the config file.
    pub urdf: PathBuf,
    pub base_link: String,
    #[serde(default)]
    pub ee_link: Option<String>,
    pub feet: Vec<String>,
    #[serde(default)]
    pub knees: Vec<String>,
    /// Base height above flat ground at the default stance [m].
    pub init_height: f64,
    /// Ordered joint groups; the actuated joint order is the groups' concatenation.
    pub groups: BTreeMap<String, Vec<String>>,
    /// The group order (TOML tables do not keep order). Defaults to `legs`, then `arm`, then
    /// the others alphabetically.
    #[serde(default)]
    pub group_order: Vec<String>,
    pub default_joint_pos: BTreeMap<String, f64>,
    pub actuators: Vec<ActuatorGroup>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorGroup {
    pub joints: Vec<String>,
    #[serde(flatten)]
    pub motor: DcMotor,
}

/// A joint the controller commands, in policy order.
#[derive(Clone, Debug)]
pub struct ActuatedJoint {
    pub name: String,
    /// Index into `RobotModel::joints`.
    pub model_joint: usize,
    pub group: String,
    pub motor: DcMotor,
    pub default_pos: f64,
}

/// A URDF model together with its validated config.
#[derive(Clone, Debug)]
pub struct Robot {
    pub model: RobotModel,
    pub config: RobotConfig,
    /// Actuated joints in policy order (group order, then the order inside each group).
    pub joints: Vec<ActuatedJoint>,
    /// Body indices of the feet, in config order.
    pub feet: Vec<usize>,
    /// Body indices whose ground contact ends an episode (knees).
    pub knees: Vec<usize>,
    /// Range of `joints` per group name.
    pub group_ranges: BTreeMap<String, std::ops::Range<usize>>,
}

impl Robot {
    /// Loads `robot.toml` and the URDF it names.
    pub fn load(config_path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(config_path).map_err(|source| ModelError::Io {
            path: config_path.to_owned(),
            source,
        })?;
        let config: RobotConfig = toml::from_str(&text).map_err(|e| ModelError::Config {
            path: config_path.to_owned(),
            message: e.to_string(),
        })?;
        let dir = config_path.parent().unwrap_or(Path::new("."));
        let model = load_urdf_file(&dir.join(&config.urdf))?;
        Self::new(model, config)
    }

    pub fn new(model: RobotModel, config: RobotConfig) -> Result<Self> {
        let link_body = |link: &str, context: &str| -> Result<usize> {
            model
                .frame(link)
                .map(|f| f.body)
                .ok_or_else(|| ModelError::UnknownLink {
                    link: link.to_owned(),
                    context: context.to_owned(),
                })
        };
        if link_body(&config.base_link, "base_link")? != 0 {
            return Err(ModelError::BadConfig(format!(
                "base_link `{}` is not the URDF root body `{}`",
                config.base_link, model.bodies[0].name
            )));
        }
        if let Some(ee) = &config.ee_link {
            link_body(ee, "ee_link")?;
        }
        let feet = config
            .feet
            .iter()
            .map(|l| link_body(l, "feet"))
            .collect::<Result<Vec<_>>>()?;
        let knees = config
            .knees
            .iter()
            .map(|l| link_body(l, "knees"))
            .collect::<Result<Vec<_>>>()?;
        if !config.init_height.is_finite() || config.init_height <= 0.0 {
            return Err(ModelError::BadConfig(format!(
                "init_height must be finite and > 0, got {}",
                config.init_height
            )));
        }

        let order = group_order(&config)?;
        let mut motors: BTreeMap<&str, &DcMotor> = BTreeMap::new();
        for (gi, group) in config.actuators.iter().enumerate() {
            group
                .motor
                .validate()
                .map_err(|e| ModelError::BadConfig(format!("actuators[{gi}]: {e}")))?;
            for j in &group.joints {
                if model.joint_index(j).is_none() {
                    return Err(ModelError::UnknownJoint {
                        joint: j.clone(),
                        context: format!("actuators[{gi}]"),
                    });
                }
                if motors.insert(j, &group.motor).is_some() {
                    return Err(ModelError::BadConfig(format!(
                        "joint `{j}` has two actuator entries"
                    )));
                }
            }
        }
        for (j, q) in &config.default_joint_pos {
            if model.joint_index(j).is_none() {
                return Err(ModelError::UnknownJoint {
                    joint: j.clone(),
                    context: "default_joint_pos".into(),
                });
            }
            if !q.is_finite() {
                return Err(ModelError::BadConfig(format!(
                    "default_joint_pos.{j} is not finite"
                )));
            }
        }

        let mut joints = Vec::new();
        let mut group_ranges = BTreeMap::new();
        for g in &order {
            let start = joints.len();
            for name in &config.groups[g] {
                let model_joint =
                    model
                        .joint_index(name)
                        .ok_or_else(|| ModelError::UnknownJoint {
                            joint: name.clone(),
                            context: format!("groups.{g}"),
                        })?;
                if joints
                    .iter()
                    .any(|a: &ActuatedJoint| a.model_joint == model_joint)
                {
                    return Err(ModelError::BadConfig(format!(
                        "joint `{name}` is in two groups"
                    )));
                }
                let motor = motors.get(name.as_str()).ok_or_else(|| {
                    ModelError::BadConfig(format!("joint `{name}` has no actuator entry"))
                })?;
                let default_pos = *config.default_joint_pos.get(name).ok_or_else(|| {
                    ModelError::BadConfig(format!("joint `{name}` has no default_joint_pos"))
                })?;
                joints.push(ActuatedJoint {
                    name: name.clone(),
                    model_joint,
                    group: g.clone(),
                    motor: (*motor).clone(),
                    default_pos,
                });
            }
            group_ranges.insert(g.clone(), start..joints.len());
        }
        // Every movable joint must be commanded: a passive joint would flop and the policy
        // would silently lose control of part of the robot.
        if let Some(j) = model
            .joints
            .iter()
            .find(|j| !joints.iter().any(|a| a.name == j.name))
        {
            return Err(ModelError::BadConfig(format!(
                "movable joint `{}` is in no group",
                j.name
            )));
        }
        Ok(Self {
            model,
            config,
            joints,
            feet,
            knees,
            group_ranges,
        })
    }

    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    pub fn group(&self, name: &str) -> std::ops::Range<usize> {
        self.group_ranges.get(name).cloned().unwrap_or(0..0)
    }

    pub fn default_positions(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.default_pos).collect()
    }

    /// Default positions indexed like `RobotModel::joints` (for forward kinematics).
    pub fn to_model_order(&self, q: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.model.joints.len()];
        for (a, &v) in self.joints.iter().zip(q) {
            out[a.model_joint] = v;
        }
        out
    }
}

fn group_order(config: &RobotConfig) -> Result<Vec<String>> {
    if !config.group_order.is_empty() {
        for g in &config.group_order {
            if !config.groups.contains_key(g) {
                return Err(ModelError::BadConfig(format!(
                    "group_order names `{g}`, which is not in [groups]"
                )));
            }
        }
        if config.group_order.len() != config.groups.len() {
            return Err(ModelError::BadConfig(
                "group_order must list every group exactly once".into(),
            ));
        }
        return Ok(config.group_order.clone());
    }
    let mut order: Vec<String> = ["legs", "arm"]
        .iter()
        .filter(|g| config.groups.contains_key(**g))
        .map(|g| g.to_string())
        .collect();
    for g in config.groups.keys() {
        if !order.contains(g) {
            order.push(g.clone());
        }
    }
    Ok(order)
}

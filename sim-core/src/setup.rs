//! Everything an actor needs to build its environments, as one config section, and the
//! builder that turns it into a ready `PoseTrackingEnv`. The default robot is compiled in, so a
//! container or a fresh clone needs no asset files.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::env::{BankConfig, InitialStateBank};
use crate::physics::PhysicsConfig;
use crate::robot::{load_urdf_str, ModelError, Robot, RobotConfig};
use crate::task::{PoseTrackingEnv, TaskConfig, Workspace};
use crate::terrain::{Terrain, TerrainConfig};

/// The built-in robot's files.
const ALMA_TOML: &str = include_str!("../../assets/robots/alma/robot.toml");
const ALMA_URDF: &str = include_str!("../../assets/robots/alma/alma.urdf");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// `"builtin:alma"` or a path to a robot.toml.
    pub robot: String,
    pub physics: PhysicsConfig,
    pub terrain: TerrainConfig,
    pub bank: BankConfig,
    pub task: TaskConfig,
    /// Where the sampled command workspace is cached (none: sample every time).
    pub workspace_cache: Option<PathBuf>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            robot: "builtin:alma".into(),
            physics: PhysicsConfig::default(),
            terrain: TerrainConfig::default(),
            bank: BankConfig::default(),
            task: TaskConfig::default(),
            workspace_cache: Some(PathBuf::from(".cache/wbc")),
        }
    }
}

/// The shared, read-only pieces a batch of envs is made from.
#[derive(Clone)]
pub struct SimAssets {
    pub robot: Arc<Robot>,
    pub terrain: Arc<Terrain>,
    pub bank: Arc<InitialStateBank>,
    pub workspace: Arc<Workspace>,
}

pub fn load_robot(spec: &str) -> Result<Robot, ModelError> {
    match spec {
        "builtin:alma" => {
            let config: RobotConfig =
                toml::from_str(ALMA_TOML).map_err(|e| ModelError::Config {
                    path: "builtin:alma".into(),
                    message: e.to_string(),
                })?;
            Robot::new(load_urdf_str(ALMA_URDF)?, config)
        }
        path => Robot::load(Path::new(path)),
    }
}

impl SimConfig {
    /// Loads the robot, generates the terrain, builds the initial-state bank for every tile and
    /// samples (or loads) the command workspace.
    pub fn assets(&self) -> Result<SimAssets, String> {
        self.task.validate()?;
        let robot = Arc::new(load_robot(&self.robot).map_err(|e| e.to_string())?);
        let terrain = Arc::new(Terrain::generate(&self.terrain).map_err(|e| e.to_string())?);
        let tiles: Vec<usize> = (0..terrain.tiles().len()).collect();
        let bank = Arc::new(InitialStateBank::build(
            &robot,
            &terrain,
            &tiles,
            &self.physics,
            &self.bank,
        ));
        let workspace = Arc::new(Workspace::load_or_sample(
            &robot,
            &self.task.commands,
            self.workspace_cache.as_deref(),
        ));
        Ok(SimAssets {
            robot,
            terrain,
            bank,
            workspace,
        })
    }

    pub fn make_env(
        &self,
        assets: &SimAssets,
        num_envs: usize,
        seed: u64,
    ) -> Result<PoseTrackingEnv, String> {
        PoseTrackingEnv::new(
            assets.robot.clone(),
            assets.terrain.clone(),
            assets.bank.clone(),
            assets.workspace.clone(),
            self.task.clone(),
            self.physics.clone(),
            num_envs,
            seed,
        )
    }
}

//! The evaluation's policy controller (the deployment runtime's plain-Rust network) gives the
//! actions libtorch gives, on real observations of the smoke task, with and without an
//! observation normaliser.

use std::path::{Path, PathBuf};

use learner::cluster::RunConfig;
use learner::eval::PolicyController;
use sim_core::eval::Controller;
use tch::{Kind, Tensor};

mod common;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn runtime_controller_matches_libtorch_on_task_observations() {
    tch::set_num_threads(1);
    let mut config = RunConfig::from_file(&root().join("configs/smoke.toml")).unwrap();
    config.sim.workspace_cache = Some(root().join(".cache/wbc"));
    let assets = config.sim.assets().unwrap();
    let mut env = config.sim.make_env(&assets, 8, 5).unwrap();
    let (n, od, ad) = (env.num_envs(), env.obs_dim(), env.action_dim());
    // A few steps so the rows differ from the reset state.
    let push = vec![0.3f32; n * ad];
    for _ in 0..5 {
        env.step(&push);
    }
    for normalise in [false, true] {
        let mut model_config = config.train.model.clone();
        model_config.actor_obs_normalization = normalise;
        let mut model = common::model_for(&model_config, &env, 9);
        let obs = Tensor::from_slice(env.observations()).view([n as i64, od as i64]);
        if let Some(norm) = model.policy.obs_norm.as_mut() {
            // Statistics far from (0, 1), so the normaliser is really exercised.
            norm.update(&(&obs * 3.0 + 1.5));
        }
        let want: Vec<f32> = Vec::try_from(
            model
                .policy
                .act_inference(&obs)
                .to_kind(Kind::Float)
                .flatten(0, -1),
        )
        .unwrap();
        let mut got = vec![f32::NAN; n * ad];
        PolicyController::new(&model.policy)
            .unwrap()
            .act(&env, &mut got);
        let worst = want
            .iter()
            .zip(&got)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-5,
            "normaliser {normalise}: runtime and libtorch differ by {worst}"
        );
        assert!(want.iter().any(|a| a.abs() > 1e-3), "a non-trivial policy");
    }
}

//! Starting a run from a checkpoint trained on fewer observation groups ("net surgery").
//!
//! A new observation group (joint velocities, say) changes the first layer of the actor and of
//! the critic, so a checkpoint of the old layout cannot be resumed. [`widen_checkpoint`] builds
//! one that can: every old input column keeps its weights, Adam moments and normaliser
//! statistics at its place in the new layout, and every new column gets zero weights and zero
//! moments. The widened networks therefore compute exactly what the old ones did, whatever the
//! new inputs hold, and PPO grows the new weights from there, as it would any other.
//!
//! A new column's normaliser starts at mean 0, std 1 with the old running count, so in effect it
//! stays there for the rest of the run (each batch moves it by its share of the count): inputs of
//! order one, like joint velocities in rad/s, suit that; large-valued groups would want their
//! own statistics.

use sim_core::task::{ObsGroup, ObsLayout};
use tch::Tensor;

use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::error::{Error, Result};
use crate::model::ModelDims;

/// For each column of `new`, the column of `old` it takes over, or `None` for a new input.
/// Every group of `old` must be in `new` with the same size (widening never drops an input).
pub fn column_map(old: &ObsLayout, new: &ObsLayout) -> Result<Vec<Option<usize>>> {
    for &(group, n) in &old.groups {
        match new.groups.iter().find(|g| g.0 == group) {
            Some(&(_, m)) if m == n => {}
            Some(&(_, m)) => {
                return Err(Error::Config(format!(
                    "observation group {group:?} has {n} values in the checkpoint's layout and {m} in the new one"
                )))
            }
            None => {
                return Err(Error::Config(format!(
                    "the new observation layout drops group {group:?}; widening only adds groups"
                )))
            }
        }
    }
    let mut map = Vec::with_capacity(new.dim());
    for &(group, n) in &new.groups {
        let from = old.offset(group);
        map.extend((0..n).map(|i| from.map(|o| o + i)));
    }
    Ok(map)
}

/// The groups `new` has and `old` lacks.
pub fn added_groups(old: &ObsLayout, new: &ObsLayout) -> Vec<ObsGroup> {
    new.groups
        .iter()
        .filter(|(g, _)| old.offset(*g).is_none())
        .map(|g| g.0)
        .collect()
}

/// `src` with its last dimension rearranged by `map`: column j of the result is `src`'s column
/// `map[j]`, or `fill` where that is `None`.
fn remap_last_dim(src: &Tensor, map: &[Option<usize>], fill: f64) -> Tensor {
    let mut shape = src.size();
    let last = shape.len() - 1;
    shape[last] = map.len() as i64;
    let out = Tensor::full(&shape, fill, (src.kind(), src.device()));
    tch::no_grad(|| {
        for (j, from) in map.iter().enumerate() {
            if let Some(i) = from {
                out.narrow(last as i64, j as i64, 1)
                    .copy_(&src.narrow(last as i64, *i as i64, 1));
            }
        }
    });
    out
}

/// How a named tensor of the model, or the Adam moments of one (only trainable weights have
/// them), widens: the column map it follows and the value of a new column, or `None` when it
/// does not depend on the observation width.
fn widening<'a>(
    name: &str,
    actor: &'a [Option<usize>],
    critic: &'a [Option<usize>],
) -> Option<(&'a [Option<usize>], f64)> {
    match name.split_once('.') {
        // A new input starts disconnected.
        Some(("actor", "0.weight")) => Some((actor, 0.0)),
        Some(("critic", "0.weight")) => Some((critic, 0.0)),
        Some(("actor_obs_norm", "mean")) => Some((actor, 0.0)),
        Some(("critic_obs_norm", "mean")) => Some((critic, 0.0)),
        Some(("actor_obs_norm", "var" | "std")) => Some((actor, 1.0)),
        Some(("critic_obs_norm", "var" | "std")) => Some((critic, 1.0)),
        // Everything else, the normalisers' sample count (one scalar for all columns) included.
        _ => None,
    }
}

/// A copy of `ckpt` whose actor reads `actor.1` and whose critic reads `critic.1` instead of the
/// layouts `actor.0` / `critic.0` it was trained on, and whose recorded config is `config`.
/// Iteration, sample count, learning rate, RNG streams and curriculum state carry over, so
/// `wbc train` resumes it as if it had been trained on the new layout.
pub fn widen_checkpoint(
    ckpt: &Checkpoint,
    actor: (&ObsLayout, &ObsLayout),
    critic: (&ObsLayout, &ObsLayout),
    config: TrainConfig,
) -> Result<Checkpoint> {
    let dims = ckpt.meta.model_dims;
    if dims.obs_dim != actor.0.dim() || dims.critic_obs_dim != critic.0.dim() {
        return Err(Error::Config(format!(
            "the checkpoint's networks read {} (actor) and {} (critic) observations, but the \
             config it was trained with gives {} and {}: pass the run's own config",
            dims.obs_dim,
            dims.critic_obs_dim,
            actor.0.dim(),
            critic.0.dim()
        )));
    }
    let actor_map = column_map(actor.0, actor.1)?;
    let critic_map = column_map(critic.0, critic.1)?;
    let widen = |name: &str, t: &Tensor| match widening(name, &actor_map, &critic_map) {
        Some((map, fill)) => remap_last_dim(t, map, fill),
        None => t.detach().copy(),
    };
    let mut meta = ckpt.meta.clone();
    meta.model_dims = ModelDims {
        obs_dim: actor.1.dim(),
        critic_obs_dim: critic.1.dim(),
        action_dim: dims.action_dim,
    };
    meta.config = config;
    Ok(Checkpoint {
        meta,
        model: ckpt
            .model
            .iter()
            .map(|(n, t)| (n.clone(), widen(n, t)))
            .collect(),
        adam: ckpt
            .adam
            .iter()
            .map(|(n, m, v)| (n.clone(), widen(n, m), widen(n, v)))
            .collect(),
        env_state: ckpt.env_state.clone(),
    })
}

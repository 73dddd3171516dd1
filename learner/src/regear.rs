//! Raising a trained policy's gain on one joint group's actions ("regearing").
//!
//! In target-velocity mode an action is a joint target's speed as a share of its bound, and the
//! env clips it to ±1. Multiplying the rows of the actor's last layer (weights and bias) that
//! produce those actions by `k` makes the mean action `k` times larger; where that passes ±1 the
//! clip holds the speed at its bound, so the bound is unchanged and only the gain below it
//! rises. Session 24 found the shipped policy's arm under-geared this way: its error still falls
//! at the end of each command (8 cm at 4 s against 10.4 cm over the window), and twice to three
//! times its arm actions at evaluation cut the held-out mean by 1.5 cm, and twice its leg
//! actions on top of that held the trunk stiller and fell less (docs/RESULTS.md).
//!
//! The Adam moments of the scaled rows follow the reparametrisation (the gradient with respect
//! to `k·w` is `1/k` that with respect to `w`): first moments divided by `k`, second by `k²`,
//! so `wbc train` resumes the regeared checkpoint as if it had been trained that way.

use std::ops::Range;

use tch::Tensor;

use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};

/// The actor's output layer: the highest-numbered `actor.{i}.weight` of the state dict.
fn output_layer(ckpt: &Checkpoint) -> Result<usize> {
    ckpt.model
        .iter()
        .filter_map(|(n, _)| {
            n.strip_prefix("actor.")?
                .strip_suffix(".weight")?
                .parse()
                .ok()
        })
        .max()
        .ok_or_else(|| Error::Config("the checkpoint has no actor layers".into()))
}

/// `t` with its rows (first dimension) `rows` multiplied by `factor`.
fn scale_rows(t: &Tensor, rows: &Range<usize>, factor: f64) -> Tensor {
    let out = t.detach().copy();
    tch::no_grad(|| {
        let mut part = out.narrow(0, rows.start as i64, rows.len() as i64);
        let scaled = &part * factor;
        part.copy_(&scaled);
    });
    out
}

/// A copy of `ckpt` whose mean actions `columns` are `gain` times the original's (before the
/// env's clip); everything else (the other actions, the critic, the exploration noise, the
/// iteration, the RNG streams, the curriculum) as it was.
pub fn regear_checkpoint(
    ckpt: &Checkpoint,
    columns: Range<usize>,
    gain: f64,
) -> Result<Checkpoint> {
    if !(gain.is_finite() && gain > 0.0) {
        return Err(Error::Config(format!(
            "the gain must be finite and > 0, got {gain}"
        )));
    }
    let actions = ckpt.meta.model_dims.action_dim;
    if columns.is_empty() || columns.end > actions {
        return Err(Error::Config(format!(
            "action columns {columns:?} are empty or beyond the policy's {actions} actions"
        )));
    }
    let last = output_layer(ckpt)?;
    let (weight, bias) = (format!("actor.{last}.weight"), format!("actor.{last}.bias"));
    let scaled = |name: &str| name == weight || name == bias;
    let mut out = Checkpoint {
        meta: ckpt.meta.clone(),
        model: Vec::with_capacity(ckpt.model.len()),
        adam: Vec::with_capacity(ckpt.adam.len()),
        env_state: ckpt.env_state.clone(),
    };
    for (n, t) in &ckpt.model {
        if scaled(n) && t.size()[0] != actions as i64 {
            return Err(Error::Config(format!(
                "{n} has {} rows, the policy {actions} actions",
                t.size()[0]
            )));
        }
        let t = if scaled(n) {
            scale_rows(t, &columns, gain)
        } else {
            t.detach().copy()
        };
        out.model.push((n.clone(), t));
    }
    for (n, m, v) in &ckpt.adam {
        let (m, v) = if scaled(n) {
            (
                scale_rows(m, &columns, 1.0 / gain),
                scale_rows(v, &columns, 1.0 / (gain * gain)),
            )
        } else {
            (m.detach().copy(), v.detach().copy())
        };
        out.adam.push((n.clone(), m, v));
    }
    Ok(out)
}

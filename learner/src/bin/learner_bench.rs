//! Times the PPO learning phase on a full-size batch (default 4096 envs × 24 steps = 98 304
//! samples, 54 obs, 18 actions, [512, 256, 128], 5 epochs × 4 mini-batches) against rsl_rl's
//! (`learner/benches/rsl_rl_ppo.py`, compute_returns + update, what rsl_rl reports as
//! `learn_time`) with the same settings and thread count.
//!
//! The two are measured in the same run and *interleaved* (Rust update, rsl_rl update, Rust, …)
//! so both see the same machine load; medians and minima are reported. Prints JSON lines: one
//! per thread count, then a summary.
//!
//! ```text
//! cargo run -p learner --bin learner-bench -- --threads 2,1
//! ```
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Instant;

use clap::Parser;
use learner::ppo::UpdateTimings;
use learner::storage::{Rollout, RolloutSpec, StepData};
use learner::{ModelDims, Ppo, TrainConfig};
use serde_json::{json, Value};
use tch::{Device, Kind, Tensor};

#[derive(Parser)]
#[command(about = "Benchmark the learner's PPO update against rsl_rl's")]
struct Args {
    #[arg(long, default_value_t = 4096)]
    num_envs: usize,
    #[arg(long, default_value_t = 24)]
    steps: usize,
    #[arg(long, default_value_t = 54)]
    obs_dim: usize,
    #[arg(long, default_value_t = 18)]
    actions: usize,
    #[arg(long, default_value = "512,256,128", value_delimiter = ',')]
    hidden: Vec<usize>,
    /// Thread counts to measure, comma separated.
    #[arg(long, default_value = "2,1", value_delimiter = ',')]
    threads: Vec<usize>,
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Skip the rsl_rl measurement.
    #[arg(long)]
    no_rsl_rl: bool,
    /// Run the Rust side with glibc's default malloc settings (see `learner::perf`).
    #[arg(long)]
    no_tune_allocator: bool,
    /// Also measure rsl_rl with the same allocator settings as the Rust side.
    #[arg(long)]
    rsl_rl_tuned: bool,
    /// Python with torch (and rsl-rl-lib, which the script installs if missing).
    #[arg(long)]
    python: Option<PathBuf>,
}

const TUNABLES: &str = "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=2147483647";

fn fill(rollout: &mut Rollout, ppo: &Ppo, a: &Args) -> learner::Result<()> {
    let s = rollout.spec();
    let (n, dev) = (s.num_envs as i64, ppo.model.device());
    let f = (Kind::Float, dev);
    for t in 0..s.num_steps {
        let obs = Tensor::randn([n, a.obs_dim as i64], f);
        let noise = Tensor::randn([n, a.actions as i64], f);
        let out = ppo.model.policy.act(&obs, &noise);
        let dones = Tensor::rand([n], f).lt(1.0 / 250.0);
        let time_outs = dones.logical_and(&Tensor::rand([n], f).lt(0.5));
        let terminated = dones.logical_and(&time_outs.logical_not());
        rollout.write_step(
            t,
            0,
            &StepData {
                critic_obs: obs.shallow_clone(),
                bootstrap_critic_obs: Some(Tensor::randn([n, a.obs_dim as i64], f)),
                obs,
                actions: out.actions,
                log_prob: out.log_prob,
                action_mean: out.mean,
                action_std: out.std,
                reward: Tensor::randn([n], f),
                terminated,
                truncated: time_outs,
            },
        )?;
    }
    rollout.set_last_critic_obs(0, &Tensor::randn([n, a.obs_dim as i64], f))
}

/// rsl_rl in a child process, timing one learning phase per request.
struct PyPeer {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    info: Value,
    times: Vec<f64>,
    update_only: Vec<f64>,
}

impl PyPeer {
    fn spawn(a: &Args, threads: usize, tuned: bool) -> Result<PyPeer, String> {
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let py = a
            .python
            .clone()
            .unwrap_or_else(|| root.parent().unwrap().join(".venv/bin/python"));
        let script = root.join("benches/rsl_rl_ppo.py");
        let mut cmd = Command::new(&py);
        if tuned {
            cmd.env("GLIBC_TUNABLES", TUNABLES);
        }
        let hidden = a
            .hidden
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let mut child = cmd
            .arg(&script)
            .arg("--serve")
            .args([
                "--num-envs",
                &a.num_envs.to_string(),
                "--steps",
                &a.steps.to_string(),
            ])
            .args([
                "--obs-dim",
                &a.obs_dim.to_string(),
                "--actions",
                &a.actions.to_string(),
            ])
            .args(["--hidden", &hidden, "--threads", &threads.to_string()])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("{}: {e} (run scripts/setup.sh)", py.display()))?;
        let stdin = child.stdin.take().unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).map_err(|e| e.to_string())?;
        let mut info: Value = serde_json::from_str(&line)
            .map_err(|e| format!("rsl_rl_ppo.py did not start ({e}): {line:?}"))?;
        info["tuned_allocator"] = json!(tuned);
        Ok(PyPeer {
            child,
            stdin,
            stdout,
            info,
            times: vec![],
            update_only: vec![],
        })
    }

    fn run(&mut self, record: bool) -> Result<(), String> {
        self.stdin
            .write_all(b"go\n")
            .and_then(|_| self.stdin.flush())
            .map_err(|e| e.to_string())?;
        let mut line = String::new();
        self.stdout
            .read_line(&mut line)
            .map_err(|e| e.to_string())?;
        let v: Value =
            serde_json::from_str(&line).map_err(|e| format!("bad reply {line:?}: {e}"))?;
        if record {
            self.times.push(v["learn_s"].as_f64().unwrap_or(f64::NAN));
            self.update_only
                .push(v["update_only_s"].as_f64().unwrap_or(f64::NAN));
        }
        Ok(())
    }

    fn report(mut self) -> Value {
        let _ = self.stdin.write_all(b"quit\n");
        let _ = self.child.wait();
        let mut v = self.info.clone();
        if let Some(o) = v.as_object_mut() {
            o.remove("ready");
        }
        v["learn_s"] = json!(self.times);
        v["learn_median_s"] = json!(median(&self.times));
        v["learn_min_s"] = json!(min(&self.times));
        v["update_only_median_s"] = json!(median(&self.update_only));
        v
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if s.is_empty() {
        f64::NAN
    } else if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        0.5 * (s[s.len() / 2 - 1] + s[s.len() / 2])
    }
}

fn min(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

fn bench(a: &Args, threads: usize) -> learner::Result<Value> {
    let mut cfg = TrainConfig {
        num_threads: threads,
        device: a.device.clone(),
        tune_allocator: !a.no_tune_allocator,
        ..Default::default()
    };
    cfg.model.actor_hidden_dims = a.hidden.clone();
    cfg.model.critic_hidden_dims = a.hidden.clone();
    cfg.ppo.num_steps_per_env = a.steps;
    cfg.apply_process_settings();
    tch::manual_seed(0);
    let dims = ModelDims {
        obs_dim: a.obs_dim,
        critic_obs_dim: a.obs_dim,
        action_dim: a.actions,
    };
    let mut ppo = Ppo::new(&cfg, dims)?;
    let spec = RolloutSpec {
        num_steps: a.steps,
        num_envs: a.num_envs,
        obs_dim: a.obs_dim,
        critic_obs_dim: a.obs_dim,
        action_dim: a.actions,
    };
    let mut rollout = Rollout::new(spec, ppo.model.device())?;
    fill(&mut rollout, &ppo, a)?;

    let mut peers: Vec<Result<PyPeer, String>> = Vec::new();
    if !a.no_rsl_rl {
        peers.push(PyPeer::spawn(a, threads, false));
        if a.rsl_rl_tuned {
            peers.push(PyPeer::spawn(a, threads, true));
        }
    }
    let mut runs: Vec<(f64, UpdateTimings)> = Vec::new();
    for k in 0..a.warmup + a.repeats {
        let record = k >= a.warmup;
        let t0 = Instant::now();
        let stats = ppo.update(&rollout)?;
        if let Device::Cuda(i) = ppo.model.device() {
            tch::Cuda::synchronize(i as i64);
        }
        if record {
            runs.push((t0.elapsed().as_secs_f64(), stats.timings));
        }
        for p in peers.iter_mut() {
            if let Ok(peer) = p {
                if let Err(e) = peer.run(record) {
                    *p = Err(e);
                }
            }
        }
    }
    // Batched actor inference (what an actor process runs per step): 4096 × obs → actions.
    let obs = Tensor::randn([4096, a.obs_dim as i64], (Kind::Float, ppo.model.device()));
    let _ = ppo.model.policy.act_inference(&obs);
    let t0 = Instant::now();
    for _ in 0..20 {
        let _ = ppo.model.policy.act_inference(&obs);
    }
    let act_inference_ms = t0.elapsed().as_secs_f64() * 1e3 / 20.0;

    let walls: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let mean = |f: &dyn Fn(&UpdateTimings) -> f64| {
        runs.iter().map(|r| f(&r.1)).sum::<f64>() / runs.len() as f64
    };
    let rust = json!({
        "impl": "learner (tch)",
        "threads": tch::get_num_threads(),
        "device": a.device,
        "tuned_allocator": cfg.tune_allocator,
        "samples": spec.batch_size(),
        "learn_s": walls,
        "learn_median_s": median(&walls),
        "learn_min_s": min(&walls),
        "act_inference_4096_ms": act_inference_ms,
        "breakdown_mean_s": {
            "prepare (critic pass over batch, GAE, adv. norm)": mean(&|t| t.prepare_s),
            "gather (index_select minibatches)": mean(&|t| t.gather_s),
            "forward + losses": mean(&|t| t.forward_s),
            "backward": mean(&|t| t.backward_s),
            "optimizer (grad clip + Adam)": mean(&|t| t.optimizer_s),
            "finish (normalizer, stats)": mean(&|t| t.finish_s),
        },
    });
    println!("{rust}");
    let mut row = json!({"threads": threads, "rust_median_s": rust["learn_median_s"], "rust_min_s": rust["learn_min_s"]});
    for p in peers {
        let v = match p {
            Ok(peer) => peer.report(),
            Err(e) => json!({"impl": "rsl_rl", "error": e}),
        };
        println!("{v}");
        if let Some(m) = v["learn_median_s"].as_f64() {
            let key = if v["tuned_allocator"].as_bool() == Some(true) {
                "rsl_rl_tuned_alloc"
            } else {
                "rsl_rl"
            };
            row[format!("{key}_median_s")] = json!(m);
            row[format!("{key}_min_s")] = v["learn_min_s"].clone();
            row[format!("{key}_over_rust_median")] = json!(m / median(&walls));
            row[format!("{key}_over_rust_min")] =
                json!(v["learn_min_s"].as_f64().unwrap_or(f64::NAN) / min(&walls));
        }
    }
    Ok(row)
}

fn main() -> learner::Result<()> {
    let a = Args::parse();
    let mut summary = Vec::new();
    for &t in &a.threads {
        summary.push(bench(&a, t)?);
    }
    println!("{}", json!({"summary": summary}));
    Ok(())
}

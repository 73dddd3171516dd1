//! `wbc-eval` end to end on a random-weight policy (built in-process, exported as a bundle and
//! saved as a checkpoint): every output is written, every controller × payload gets its 8
//! commands, the same seed gives byte-identical results.json, the bundle and the checkpoint of
//! the same weights give the same numbers, and the IK baseline beats the zero action on flat
//! ground.

use std::path::{Path, PathBuf};
use std::process::Command;

use learner::checkpoint::CheckpointManager;
use learner::cluster::{dims_of, robot_info, RunConfig};
use learner::{ModelDims, Ppo};
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wbc-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A run directory with a checkpoint of random weights, its config.toml and a TensorBoard
/// file, plus the same weights exported as a bundle in RUN/export.
fn fake_run(dir: &Path) -> RunConfig {
    let text = std::fs::read_to_string(root().join("configs/smoke.toml")).unwrap();
    let config = RunConfig::from_toml(&text).unwrap();
    let (dims, robot) = dims_of(&config).unwrap();
    let ppo = Ppo::new(
        &config.train,
        ModelDims {
            obs_dim: dims.obs_dim,
            critic_obs_dim: dims.critic_obs_dim,
            action_dim: dims.action_dim,
        },
    )
    .unwrap();
    let ckpt = ppo.checkpoint(&config.train, 5).unwrap();
    CheckpointManager::new(dir.join("checkpoints"), 2)
        .unwrap()
        .save(&ckpt)
        .unwrap();
    std::fs::write(dir.join("config.toml"), config.to_toml()).unwrap();
    learner::export::export_checkpoint(
        &ckpt,
        &robot_info(&config, &robot).unwrap(),
        &dir.join("export"),
    )
    .unwrap();
    let mut w = wbc_metrics::EventWriter::create(&dir.join("tb")).unwrap();
    for i in 1..=5i64 {
        w.add_scalars(
            i * 192,
            &[
                ("command/pos_error_m", 0.5 / i as f64),
                ("command/ori_error_deg", 90.0 / i as f64),
                ("episode/return", i as f64),
                ("curriculum/level", 0.2 * i as f64),
            ],
        );
    }
    w.flush().unwrap();
    config
}

fn eval(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_wbc-eval"))
        .args(args)
        .arg("--quiet")
        .current_dir(root())
        .output()
        .expect("wbc-eval runs")
}

fn ok(args: &[&str]) {
    let out = eval(args);
    assert!(
        out.status.success(),
        "wbc-eval {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn row<'a>(res: &'a Value, controller: &str, mass: &str) -> &'a Value {
    res["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["controller"] == controller && r["mass"] == mass && r["terrain"] == "flat")
        .unwrap_or_else(|| panic!("no row for {controller} {mass}"))
}

fn is_png(p: &Path) {
    let b = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(
        b.len() > 10_000,
        "{} is only {} bytes",
        p.display(),
        b.len()
    );
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display());
}

#[test]
fn wbc_eval_writes_every_output_deterministically() {
    let dir = tmp("cli");
    let run = dir.join("run");
    fake_run(&run);
    let bundle = run.join("export");
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    let common = |out: &Path| -> Vec<String> {
        [
            "--config",
            "configs/smoke.toml",
            "--commands",
            "8",
            "--envs",
            "4",
            "--seed",
            "3",
            "--baselines",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let with_policy = |out: &Path| {
        let mut v = vec!["--policy".to_string(), bundle.display().to_string()];
        v.extend(common(out));
        v
    };
    let run_args = |v: Vec<String>| ok(&v.iter().map(String::as_str).collect::<Vec<_>>());

    run_args(with_policy(&a));
    let res = json(&a.join("results.json"));
    let masses = ["0-2", "2.5", "3", "3.5", "4", "4.5"];
    let controllers = [
        "policy",
        "policy_base_held",
        "arm_ik",
        "smooth_arm_ik",
        "arm_rate",
        "whole_body_ik",
        "zero",
    ];
    for ctrl in controllers {
        for m in masses {
            let r = row(&res, ctrl, m);
            assert_eq!(r["commands"], 8, "{ctrl} {m}: {r}");
            assert!(r["failed"].as_u64().unwrap() <= 8);
            // The share within 5 cm & 10° counts every command, a failure as a miss.
            let share = r["success"].as_f64().unwrap();
            let completed = 8 - r["failed"].as_u64().unwrap();
            assert!(
                (0.0..=completed as f64 / 8.0).contains(&share),
                "{ctrl} {m}: {r}"
            );
        }
    }
    assert_eq!(
        res["results"].as_array().unwrap().len(),
        6 * controllers.len()
    );
    assert_eq!(res["policy"]["kind"], "bundle");
    // The IK baseline tracks better than standing still (as sim-core's test shows).
    let (ik, zero) = (row(&res, "arm_ik", "0-2"), row(&res, "zero", "0-2"));
    assert!(
        ik["pos_mean_cm"].as_f64().unwrap() < zero["pos_mean_cm"].as_f64().unwrap(),
        "IK {ik} vs zero {zero}"
    );
    let md = std::fs::read_to_string(a.join("results.md")).unwrap();
    assert!(md.contains("policy, base held"), "{md}");
    assert!(md.contains("## Table I"), "{md}");
    assert!(
        md.contains("policy within 5 cm & 10° (of all)")
            && md.contains("IK baseline (arm only) pos [cm] / ori [°] (failed; within 5 cm & 10°)"),
        "{md}"
    );
    assert!(
        md.contains("| 0–2 (uniform) |") && md.contains("| 4.5 |"),
        "{md}"
    );
    assert!(md.contains("0.83 / 3.45"), "{md}");
    // By what the commands need: every class of every flat run, counts summing to the set.
    assert!(
        md.contains("what the command needs of a robot that keeps its feet"),
        "{md}"
    );
    let by_need = res["needs"].as_array().unwrap();
    assert_eq!(by_need.len(), 6 * controllers.len() * 3);
    for ctrl in controllers {
        let n: u64 = by_need
            .iter()
            .filter(|r| r["controller"] == ctrl && r["mass"] == "0-2")
            .map(|r| r["commands"].as_u64().unwrap())
            .sum();
        assert_eq!(n, 8, "{ctrl}");
    }
    let csv = std::fs::read_to_string(a.join("commands.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 6 * controllers.len() * 8);
    // The trunk's window speeds: empty for a failed command, zero with the base held, and
    // the free policy's trunk moves (it stands on its legs). The command's geometry is there
    // for every command; standing still, the error over the window is where the end effector
    // was when the command came (the zero action holds the arm where it is).
    // What each command needs is the command's, the same for every controller and payload.
    let mut free_speed = 0.0;
    let (mut zero_rows, mut zero_gap, mut zero_ends) = (0, (0.0, 0.0), 0.0);
    let mut needs: std::collections::BTreeMap<String, String> = Default::default();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 21, "{line}");
        assert!(
            f[19].is_empty() && f[20].is_empty(),
            "no trunk plan without the trunk_plan term: {line}"
        );
        assert!(["arm", "trunk", "step"].contains(&f[14]), "{line}");
        let first = needs.entry(f[4].to_string()).or_insert(f[14].to_string());
        assert_eq!(first, f[14], "{line}");
        let g: Vec<f64> = f[10..14].iter().map(|v| v.parse().unwrap()).collect();
        let (reach, turn, radius) = (g[0], g[1], g[2]);
        assert!(
            reach > 0.0 && (0.0..=180.0).contains(&turn) && radius >= 0.0,
            "{line}"
        );
        if f[0] == "zero" && !f[5].is_empty() {
            let (p, o): (f64, f64) = (f[5].parse().unwrap(), f[6].parse().unwrap());
            zero_gap.0 += (p - reach).abs();
            zero_gap.1 += (o - turn).abs();
            zero_rows += 1;
        }
        if f[5].is_empty() {
            assert!(
                f[8].is_empty() && f[9].is_empty() && f[15].is_empty(),
                "{line}"
            );
            continue;
        }
        let (first, last): (f64, f64) = (f[15].parse().unwrap(), f[17].parse().unwrap());
        assert!(first >= 0.0 && last >= 0.0, "{line}");
        if f[0] == "zero" {
            // Standing still, the window's first and last step are where its mean is.
            let p: f64 = f[5].parse().unwrap();
            zero_ends += (first - p).abs() + (last - p).abs();
        }
        let (v, w): (f64, f64) = (f[8].parse().unwrap(), f[9].parse().unwrap());
        assert!(v >= 0.0 && w >= 0.0, "{line}");
        match f[0] {
            "policy_base_held" => assert!(v < 1e-6 && w < 1e-6, "{line}"),
            "policy" => free_speed += v + w,
            _ => {}
        }
    }
    assert!(free_speed > 0.0, "the free policy's trunk never moved");
    assert!(zero_rows > 0, "the zero action completed no command");
    // The payload sags the arm a little under the zero action; on average it stays put.
    let gap = (zero_gap.0 / zero_rows as f64, zero_gap.1 / zero_rows as f64);
    assert!(
        gap.0 < 2.0 && gap.1 < 3.0,
        "zero action: window error vs reach {gap:?}"
    );
    let ends = zero_ends / (2 * zero_rows) as f64;
    assert!(ends < 1.0, "zero action: window ends vs its mean {ends} cm");
    is_png(&a.join("error_distribution.png"));
    is_png(&a.join("error_vs_mass.png"));
    is_png(&a.join("error_vs_time.png"));
    // The error over command time: at its first step every command is running and its mean
    // error is the mean reach of the commands (commands.csv), as drawn.
    let course = std::fs::read_to_string(a.join("course.csv")).unwrap();
    assert_eq!(
        course.lines().next(),
        Some("controller,mass,setup,time_s,pos_cm,ori_deg,commands")
    );
    let start: Vec<Vec<&str>> = course
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[3] == "0.00")
        .collect();
    assert_eq!(start.len(), 6 * controllers.len(), "one start per run");
    for f in &start {
        assert_eq!(f[6], "8", "every command is running at its start: {f:?}");
        let reach: Vec<f64> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|g| g[0] == f[0] && g[1] == f[1])
            .map(|g| g[10].parse().unwrap())
            .collect();
        let mean = reach.iter().sum::<f64>() / reach.len() as f64;
        let pos: f64 = f[4].parse().unwrap();
        assert!(
            (pos - mean).abs() < 0.01,
            "{f:?}: start {pos} vs reach {mean}"
        );
    }
    // The IK baseline ends nearer than it started; the JSON and the table carry the times.
    let ik = res["courses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["controller"] == "arm_ik" && c["mass"] == "0-2")
        .unwrap();
    let pts = ik["points"].as_array().unwrap();
    assert_eq!(pts.len(), 5, "{ik}");
    let p = |k: usize| pts[k]["pos_mean_cm"].as_f64().unwrap();
    assert!(p(4) < 0.5 * p(0), "IK over time: {ik}");
    assert!(md.contains("## Error over command time"), "{md}");

    // Same seed, same everything: byte-identical results (extra outputs change nothing).
    let mut v = with_policy(&b);
    v.extend(["--record", "1", "--run-dir", run.to_str().unwrap()].map(String::from));
    run_args(v);
    assert_eq!(
        std::fs::read(a.join("results.json")).unwrap(),
        std::fs::read(b.join("results.json")).unwrap(),
        "results.json differs between two runs with the same seed"
    );
    is_png(&b.join("training_curves.png"));
    let html = std::fs::read_to_string(b.join("episodes.html")).unwrap();
    assert!(!html.contains("https://") && !html.contains("http://"));
    let start = html
        .find(r#"<script id="data" type="application/json">"#)
        .unwrap();
    let body = &html[start..];
    let body = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    let page: Value = serde_json::from_str(&body.replace("<\\/", "</")).unwrap();
    let eps = page["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), controllers.len(), "one episode per controller");
    let nb = page["bodies"].as_array().unwrap().len();
    assert!(nb > 10);
    for e in eps {
        let frames = e["t"].as_array().unwrap().len();
        assert!(frames >= 100, "{frames} frames");
        assert_eq!(e["poses"][0].as_array().unwrap().len(), nb * 7);
        assert_eq!(e["commands"].as_array().unwrap().len(), 3);
        // The base-held ablation really holds the base: body 0 never moves.
        if e["controller"] == "policy_base_held" {
            let base = |f: usize| -> Vec<f64> {
                e["poses"][f].as_array().unwrap()[..3]
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            let first = base(0);
            for f in 1..frames {
                let p = base(f);
                let d = (0..3).map(|k| (p[k] - first[k]).abs()).fold(0.0, f64::max);
                assert!(d < 1e-3, "frame {f}: base at {p:?}, started at {first:?}");
            }
        }
    }

    // The checkpoint of the same weights (config and curves found in the run directory).
    let v = vec![
        "--checkpoint".to_string(),
        run.display().to_string(),
        "--commands".into(),
        "8".into(),
        "--envs".into(),
        "4".into(),
        "--seed".into(),
        "3".into(),
        "--masses".into(),
        "0-2".into(),
        "--out".into(),
        c.display().to_string(),
    ];
    run_args(v);
    let rc = json(&c.join("results.json"));
    assert_eq!(rc["policy"]["kind"], "checkpoint");
    assert_eq!(rc["policy"]["iteration"], 5);
    assert_eq!(rc["results"].as_array().unwrap().len(), 1);
    assert_eq!(rc["results"][0], *row(&res, "policy", "0-2"));
    is_png(&c.join("training_curves.png"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wbc_eval_refuses_bad_inputs_clearly() {
    let out = eval(&["--commands", "8"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to evaluate"));

    let out = eval(&["--baselines", "--masses", "2-1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--masses"));

    let out = eval(&["--baselines", "--terrains", "lava"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown terrain"));

    // A mistyped --run-dir is named before the evaluation runs, not after it.
    let out = eval(&["--baselines", "--run-dir", "runs/no-such-run"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--run-dir") && !err.contains("wbc-eval: run config"),
        "{err}"
    );

    // A checkpoint file outside a run's checkpoints/ reads the config.toml beside it (as in
    // the shipped bundle's checkpoint/ folder), not the embedded default.
    let dir = tmp("beside");
    let run = dir.join("run");
    fake_run(&run);
    let file = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::copy(&file, dir.join("policy.ckpt")).unwrap();
    std::fs::copy(run.join("config.toml"), dir.join("config.toml")).unwrap();
    let out = eval(&[
        "--checkpoint",
        dir.join("policy.ckpt").to_str().unwrap(),
        "--terrains",
        "lava",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let want = format!("run config from {}", dir.join("config.toml").display());
    assert!(err.contains(&want), "{err}");
    let _ = std::fs::remove_dir_all(&dir);

    // A policy whose observation size does not match the config's.
    let dir = tmp("bad");
    let ac = learner::ActorCritic::new(
        &learner::ModelConfig {
            actor_hidden_dims: vec![8],
            critic_hidden_dims: vec![8],
            ..Default::default()
        },
        ModelDims {
            obs_dim: 50,
            critic_obs_dim: 50,
            action_dim: 18,
        },
        tch::Device::Cpu,
        0,
    )
    .unwrap();
    std::fs::write(
        dir.join("policy.safetensors"),
        ac.policy.to_safetensors_bytes(&[]).unwrap(),
    )
    .unwrap();
    let out = eval(&[
        "--policy",
        dir.to_str().unwrap(),
        "--config",
        "configs/smoke.toml",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("takes 50 observations"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);

    // A target-velocity bundle under a position-action config: refused before any episode.
    let dir = tmp("velocity");
    let src = root().join("assets/policies/default");
    std::fs::copy(
        src.join("policy.safetensors"),
        dir.join("policy.safetensors"),
    )
    .unwrap();
    let mut m: Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("manifest.json")).unwrap()).unwrap();
    m["extra"]["target_max_rate"] = serde_json::json!(1.8);
    std::fs::write(dir.join("manifest.json"), m.to_string()).unwrap();
    let out = eval(&["--policy", dir.to_str().unwrap(), "--commands", "8"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("target-velocity actions at 1.8 rad/s") && err.contains("position actions"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The manifest's `extra.target_max_rate`: one number where every joint shares the bound, one
/// per joint where a group has its own; `RobotInfo::target_max_rates` reads both back. A group
/// the robot lacks is an error, not a bundle without its rates.
#[test]
fn manifest_rates_follow_the_config_groups() {
    let load = |name: &str| RunConfig::from_file(&root().join("configs").join(name)).unwrap();
    let train = load("train.toml");
    let (_, robot) = dims_of(&train).unwrap();
    let info = robot_info(&train, &robot).unwrap();
    assert_eq!(info.extra["target_max_rate"], serde_json::json!(1.8));
    assert_eq!(info.target_max_rates().unwrap(), Some(vec![1.8; 18]));
    let info = robot_info(&load("finetune/fast_arm.toml"), &robot).unwrap();
    let want: Vec<f64> = (0..18).map(|j| if j < 12 { 1.8 } else { 3.0 }).collect();
    assert_eq!(info.extra["target_max_rate"], serde_json::json!(want));
    assert_eq!(info.target_max_rates().unwrap(), Some(want));
    let mut bad = train.clone();
    bad.sim.task.action_mode = sim_core::task::config::ActionMode::TargetVelocity {
        max_rate: 1.8,
        group_max_rate: [("tail".to_string(), 3.0)].into(),
    };
    let e = robot_info(&bad, &robot).unwrap_err();
    assert!(e.contains("tail"), "{e}");
}

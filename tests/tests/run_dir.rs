//! What a run directory keeps and what the tools read from it, with real processes: the
//! config a run was trained with is the one resuming and exporting use, a changed config does
//! not overwrite the old one, `--iterations` counts from the run's first iteration, and inputs
//! that could only hang or be refused later (no actors, an actor the learner refuses, more
//! envs than a chunk may carry) stop with the reason.

mod common;

use std::process::{Command, Output};
use std::time::Duration;

use common::Run;

const T: Duration = Duration::from_secs(180);

fn wbc(run: &Run, args: &[&str]) -> Output {
    Command::new(&common::bins().0)
        .current_dir(&run.dir)
        .args(args)
        .output()
        .unwrap()
}

/// `wbc train --local` to `iterations`; the exit status and every output line.
fn train(run: &Run, iterations: u64) -> (bool, String) {
    let mut p = common::local_train(run, iterations);
    let status = p.child.wait().unwrap();
    let out: Vec<String> = p.lines.iter().collect();
    (status.success(), out.join("\n"))
}

#[test]
fn a_run_dir_keeps_its_config_and_counts_iterations_from_its_first() {
    // Target-velocity actions, which the embedded default does not use: the export shows
    // which config it read.
    let run = Run::new(
        "run-dir",
        "[sim.task.action_mode]\nmode = \"target_velocity\"\nmax_rate = 1.8\n",
    );
    let run_dir = run.dir.join("run");
    let (ok, out) = train(&run, 1);
    assert!(ok, "{out}");
    let first = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();

    // Exporting without --config reads the run's own config, not the embedded default.
    let out = wbc(&run, &["export", "--run-dir", "run"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("(the run's own)"), "{err}");
    let manifest = std::fs::read_to_string(run_dir.join("export/manifest.json")).unwrap();
    assert!(manifest.contains("target_max_rate"), "{manifest}");

    // An iteration below the run's is refused, and leaves the run's config as it was; the
    // refusal comes before a TensorBoard file is opened.
    let tb_files = || std::fs::read_dir(run_dir.join("tb")).unwrap().count();
    let before = tb_files();
    let (ok, out) = train(&run, 0);
    assert!(!ok, "{out}");
    assert!(
        out.contains("already at iteration 1, past iteration 0"),
        "{out}"
    );
    assert_eq!(tb_files(), before);
    assert_eq!(
        std::fs::read_to_string(run_dir.join("config.toml")).unwrap(),
        first
    );

    // Going on to a later iteration is not a change of config: nothing is kept aside.
    let (ok, out) = train(&run, 2);
    assert!(ok, "{out}");
    assert!(!run_dir.join("config.until-1.toml").exists());
    let second = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();

    // Resuming under a changed config keeps the one the run used so far.
    let mut doc: toml::Table = std::fs::read_to_string(&run.config)
        .unwrap()
        .parse()
        .unwrap();
    doc["train"]["ppo"]
        .as_table_mut()
        .unwrap()
        .insert("entropy_coef".into(), toml::Value::Float(0.002));
    std::fs::write(&run.config, toml::to_string(&doc).unwrap()).unwrap();
    let (ok, out) = train(&run, 3);
    assert!(ok, "{out}");
    assert_eq!(
        std::fs::read_to_string(run_dir.join("config.until-2.toml")).unwrap(),
        second
    );
    let now = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();
    assert!(now.contains("entropy_coef = 0.002"), "{now}");
    assert!(!second.contains("entropy_coef = 0.002"), "{second}");

    // No local actor would hang the learner waiting for data: refused up front.
    let out = wbc(
        &run,
        &["train", "--local", "--actors", "0", "--run-dir", "run2"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("--actors / --envs") && err.contains("local_actors"),
        "{err}"
    );

    // Envs whose chunk registration would refuse for its size: refused before any actor is
    // spawned (which would only be refused in turn) or the run directory is touched.
    let out = wbc(
        &run,
        &["train", "--local", "--envs", "60000", "--run-dir", "run3"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("cluster.envs_per_actor 60000") && err.contains("exceeds the limit"),
        "{err}"
    );
    assert!(!run.dir.join("run3/tb").exists());
    let _ = std::fs::remove_dir_all(&run.dir);
}

#[test]
fn an_actor_the_learner_refuses_stops_with_the_reason() {
    let run = Run::new("actor-refused", "");
    let mut learner = run.learner();
    learner.wait_for(T, "the learner listening", |l| {
        l.contains("learner listening")
    });
    // Zero envs is what the learner's registration refuses; retrying could never succeed.
    let mut actor = run.actor("empty", 0);
    actor.wait_for(T, "the refusal", |l| {
        l.contains("refused to register") && l.contains("num_envs")
    });
    let status = actor.child.wait().unwrap();
    assert!(!status.success());
    let _ = std::fs::remove_dir_all(&run.dir);
}

//! `ppo.imitation_coef` end to end: a run that asks for the imitation term needs the rows
//! `wbc pretrain` keeps in its run directory, and trains with them once they are there;
//! `ppo.imitation_joints` names a joint group of the robot.

mod common;

use std::process::Command;
use std::time::Duration;

use common::Run;

const T: Duration = Duration::from_secs(180);

/// `wbc train --local` on `run` fails, and some output line satisfies `says`.
fn refused(run: &Run, says: impl Fn(&str) -> bool) {
    let mut train = common::local_train(run, 2);
    let status = train.child.wait().unwrap();
    let out: Vec<String> = train.lines.iter().collect();
    assert!(!status.success(), "{}", out.join("\n"));
    assert!(out.iter().any(|l| says(l)), "{}", out.join("\n"));
}

#[test]
fn the_imitation_term_needs_pretrain_rows_and_trains_with_them() {
    // A group the robot does not have is refused before anything loads.
    let bad = Run::new(
        "anchor-group",
        "[train.ppo]\nimitation_coef = 0.5\nimitation_joints = \"tail\"\n",
    );
    refused(&bad, |l| {
        l.contains("ppo.imitation_joints") && l.contains("\"tail\"")
    });
    let _ = std::fs::remove_dir_all(&bad.dir);

    let run = Run::new(
        "anchor",
        "[train.ppo]\nimitation_coef = 0.5\nimitation_joints = \"arm\"\n",
    );
    let run_dir = run.dir.join("run");

    // No rows yet: the learner stops with an error that names the file and its maker.
    refused(&run, |l| {
        l.contains("imitation_near.safetensors") && l.contains("wbc pretrain")
    });

    // Pretraining the run keeps the rows (every row is nearer than 10 m).
    let pretrain = Command::new(&common::bins().0)
        .current_dir(&run.dir)
        .args(["pretrain", "--config"])
        .arg(&run.config)
        .arg("--run-dir")
        .arg(&run_dir)
        .args([
            "--envs", "4", "--rounds", "1", "--steps", "10", "--epochs", "1",
        ])
        .args(["--near-distance", "10", "--anchor-rows", "30"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&pretrain.stderr);
    assert!(pretrain.status.success(), "{err}");
    assert!(err.contains("30 near-command rows"), "{err}");
    assert!(run_dir.join("imitation_near.safetensors").exists());

    // Training now loads them, fitting the arm's six actions (after the twelve legs'), and
    // runs to the end.
    let mut train = common::local_train(&run, 2);
    train.wait_for(T, "the anchor loaded", |l| {
        l.contains("imitation anchor loaded") && l.contains("rows=30") && l.contains("12..18")
    });
    train.wait_iteration(2, T);
    let status = train.child.wait().unwrap();
    assert!(status.success(), "{}", train.seen.join("\n"));
    let _ = std::fs::remove_dir_all(&run.dir);
}

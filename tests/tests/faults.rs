//! Fault tolerance with real processes over loopback: a killed actor, a killed learner, actors
//! joining and leaving while training runs.

mod common;

use std::time::Duration;

use common::Run;

const T: Duration = Duration::from_secs(120);

/// Short timeouts so a dead actor stops holding iterations back within seconds.
const FAST: &str = r#"
[train.runner]
max_iterations = 1000
save_interval = 2

[cluster]
straggler_timeout_s = 2.0
actor_timeout_s = 4.0
"#;

#[test]
fn killed_actor_is_dropped_training_continues_and_a_new_actor_joins() {
    let run = Run::new("actor-kill", FAST);
    let mut learner = run.learner();
    let mut a = run.actor("a", 4);
    let _b = run.actor("b", 4);
    learner.wait_for(T, "two registrations", |l| {
        l.contains("name=b") && l.contains("actor registered")
    });
    let i = learner.wait_iteration(3, T);
    // Both actors contribute 4 envs each: the progress line says so.
    learner.wait_for(T, "an iteration with both actors", |l| {
        common::iteration_of(l).is_some() && l.contains("actors 2")
    });
    a.kill();
    // The learner drops the dead actor's partial work and keeps training with b alone.
    learner.wait_for(T, "an iteration with one actor", |l| {
        common::iteration_of(l).is_some() && l.contains("actors 1")
    });
    let j = learner.wait_iteration(i + 3, T);
    assert!(j >= i + 3);
    // A new actor joins at run time and gets the newest weights.
    let _c = run.actor("c", 4);
    learner.wait_for(T, "c registering", |l| {
        l.contains("name=c") && l.contains("actor registered")
    });
    learner.wait_for(T, "an iteration with two actors again", |l| {
        common::iteration_of(l).is_some_and(|k| k > j) && l.contains("actors 2")
    });
}

#[test]
fn killed_learner_resumes_from_its_newest_checkpoint_and_actors_reconnect() {
    let run = Run::new("learner-kill", FAST);
    let mut learner = run.learner();
    let _a = run.actor("a", 4);
    let _b = run.actor("b", 4);
    learner.wait_iteration(5, T);
    learner.wait_for(T, "a checkpoint", |l| l.contains("checkpoint written"));
    learner.kill();
    let ckpts: Vec<u64> = std::fs::read_dir(run.dir.join("run/checkpoints"))
        .unwrap()
        .filter_map(|e| {
            e.ok()?
                .file_name()
                .to_str()?
                .strip_prefix("ckpt_")?
                .strip_suffix(".ckpt")?
                .parse()
                .ok()
        })
        .collect();
    let newest = *ckpts.iter().max().expect("checkpoints were written");
    assert!(newest >= 4);
    // A new learner on the same run dir resumes there; the actors find it again by themselves.
    let mut learner = run.learner();
    let resumed = learner.wait_for(T, "the resume", |l| l.contains("resumed from checkpoint"));
    assert!(
        resumed.contains(&format!("iteration={newest}")),
        "{resumed}"
    );
    let k = learner.wait_iteration(newest + 1, T);
    assert!(
        k > newest && k <= newest + 2,
        "resumed at {k}, newest checkpoint {newest}"
    );
    learner.wait_for(T, "both actors back", |l| {
        common::iteration_of(l).is_some() && l.contains("actors 2")
    });
}

#[test]
fn a_killed_local_run_takes_its_actors_with_it() {
    let run = Run::new("local-kill", "");
    let mut train = common::local_train(&run, 100_000);
    train.wait_iteration(2, T);
    let pid = train.child.id();
    assert_eq!(common::children_of(pid).len(), 2, "two local actors run");
    train.kill(); // SIGKILL: no chance to clean up
    let end = std::time::Instant::now() + Duration::from_secs(60);
    while !common::children_of(pid).is_empty() {
        assert!(
            std::time::Instant::now() < end,
            "local actors outlived their learner"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

#[test]
fn a_local_run_whose_actors_all_died_stops_with_the_reason() {
    let run = Run::new("local-actors-dead", "");
    let mut train = common::local_train(&run, 100_000);
    train.wait_iteration(2, T);
    let actors = common::children_of(train.child.id());
    assert_eq!(actors.len(), 2, "two local actors run");
    for pid in actors {
        let killed = std::process::Command::new("kill")
            .args(["-9", &pid.to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
    }
    // Nobody can join a --local run: the learner stops instead of waiting for data forever.
    train.wait_for(T, "the learner's reason", |l| {
        l.contains("every local actor exited")
    });
    let status = train.child.wait().unwrap();
    assert!(!status.success());
}

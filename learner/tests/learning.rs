//! The learner must actually solve small continuous-control tasks within a fixed budget, well
//! above what a random policy scores on the same task (measured here too).
mod common;

use learner::runner::evaluate;
use learner::storage::{Rollout, RolloutSpec, StepData};
use learner::tasks::{Pendulum, PointMass};
use learner::{ModelDims, OnPolicyRunner, Ppo, VecEnv};
use tch::{Device, Tensor};

#[test]
fn point_mass_reaches_the_goal() {
    let mut eval_env = PointMass::new(64, 999);
    let random = evaluate(&mut eval_env, None, 2, 5).unwrap();
    let mut runner =
        OnPolicyRunner::new(PointMass::new(64, 1), common::small_config(1), None).unwrap();
    runner.learn(60, |_| {}).unwrap();
    let trained = evaluate(&mut eval_env, Some(&runner.ppo.model.policy), 2, 5).unwrap();
    eprintln!("point mass: random {random:.1}, trained {trained:.1}");
    assert!(random < -45.0, "random policy unexpectedly good: {random}");
    assert!(
        trained > -15.0 && trained > random + 35.0,
        "trained {trained} vs random {random}"
    );
}

#[test]
fn pendulum_swings_up() {
    let mut eval_env = Pendulum::new(64, 999);
    let random = evaluate(&mut eval_env, None, 1, 5).unwrap();
    let mut runner =
        OnPolicyRunner::new(Pendulum::new(256, 1), common::small_config(1), None).unwrap();
    runner.learn(150, |_| {}).unwrap();
    let trained = evaluate(&mut eval_env, Some(&runner.ppo.model.policy), 1, 5).unwrap();
    eprintln!("pendulum: random {random:.1}, trained {trained:.1}");
    assert!(
        random < -1000.0,
        "random policy unexpectedly good: {random}"
    );
    assert!(
        trained > -400.0 && trained > random + 600.0,
        "trained {trained} vs random {random}"
    );
}

/// Actors in the distributed system act with a policy that may be an update behind. Simulate
/// that: collect every rollout with the *previous* iteration's policy snapshot (serialised and
/// reloaded, as it would travel to an actor) and fill the rollout through the public API.
/// Because the ratio and the KL use the stored behaviour log-probs and mean/std, PPO still learns.
#[test]
fn learns_from_data_collected_by_a_lagging_policy() {
    tch::set_num_threads(1);
    let cfg = common::small_config(3);
    let mut env = PointMass::new(64, 3);
    let s = env.spec();
    let dims = ModelDims {
        obs_dim: s.obs_dim,
        critic_obs_dim: s.critic_obs_dim,
        action_dim: s.action_dim,
    };
    let mut ppo = Ppo::new(&cfg, dims).unwrap();
    let spec = RolloutSpec {
        num_steps: cfg.ppo.num_steps_per_env,
        num_envs: s.num_envs,
        obs_dim: s.obs_dim,
        critic_obs_dim: s.critic_obs_dim,
        action_dim: s.action_dim,
    };
    let mut rollout = Rollout::new(spec, Device::Cpu).unwrap();
    let mut rng = learner::rng::stream(3, learner::rng::Stream::ActionNoise);
    let snapshot = |ppo: &Ppo| {
        let bytes = ppo.model.policy.to_safetensors_bytes(&[]).unwrap();
        learner::Policy::from_safetensors_bytes(&bytes, Device::Cpu).unwrap()
    };
    let mut behaviour = snapshot(&ppo);
    let mut o = env.reset();
    let mut first_kl = None;
    let mut ramped = false;
    for it in 0..70 {
        rollout.clear();
        for t in 0..spec.num_steps {
            let obs = Tensor::from_slice(&o.obs).view([64, 4]);
            let out = behaviour.act_with_rng(&obs, &mut rng);
            let step = env.step(&Vec::<f32>::try_from(out.actions.flatten(0, -1)).unwrap());
            let flags = |v: &[bool]| {
                Tensor::from_slice(&v.iter().map(|&b| b as u8 as f32).collect::<Vec<_>>())
            };
            rollout
                .write_step(
                    t,
                    0,
                    &StepData {
                        obs,
                        critic_obs: Tensor::from_slice(&o.critic_obs).view([64, 5]),
                        actions: out.actions,
                        log_prob: out.log_prob,
                        action_mean: out.mean,
                        action_std: out.std,
                        reward: Tensor::from_slice(&step.reward),
                        terminated: flags(&step.terminated),
                        truncated: flags(&step.truncated),
                        bootstrap_critic_obs: Some(
                            Tensor::from_slice(&step.bootstrap_critic_obs).view([64, 5]),
                        ),
                    },
                )
                .unwrap();
            o = learner::Observations {
                obs: step.obs,
                critic_obs: step.critic_obs,
            };
        }
        rollout
            .set_last_critic_obs(0, &Tensor::from_slice(&o.critic_obs).view([64, 5]))
            .unwrap();
        // The actor's snapshot lags one update: it gets the weights from before this update.
        let lagged = snapshot(&ppo);
        let stats = ppo.update(&rollout).unwrap();
        if it == 1 {
            first_kl = Some(stats.kl);
        }
        let p = &cfg.ppo;
        assert!(
            p.lr_min <= stats.step_learning_rate_mean
                && stats.step_learning_rate_mean <= stats.step_learning_rate_max
                && stats.step_learning_rate_max <= p.lr_max,
            "step learning rates {} (mean) / {} (max) outside [{}, {}]",
            stats.step_learning_rate_mean,
            stats.step_learning_rate_max,
            p.lr_min,
            p.lr_max
        );
        // The adaptive rule moves the rate within an update: the rate left at the end is not
        // always the largest one stepped with.
        ramped |= stats.step_learning_rate_max > stats.learning_rate;
        behaviour = lagged;
    }
    let mut eval_env = PointMass::new(64, 999);
    let random = evaluate(&mut eval_env, None, 2, 5).unwrap();
    let trained = evaluate(&mut eval_env, Some(&ppo.model.policy), 2, 5).unwrap();
    eprintln!("lagged point mass: random {random:.1}, trained {trained:.1}, kl(it 1) {first_kl:?}");
    assert!(
        first_kl.unwrap() > 0.0,
        "behaviour and current policy should differ when lagging"
    );
    assert!(
        ramped,
        "no update stepped with a larger rate than the one it ended on"
    );
    assert!(
        trained > -15.0 && trained > random + 35.0,
        "trained {trained} vs random {random}"
    );
}

/// With on-policy data, the first mini-batch sees ratio 1 and KL 0 against the behaviour policy.
#[test]
fn fresh_data_has_unit_ratio() {
    tch::set_num_threads(1);
    let mut cfg = common::small_config(5);
    cfg.ppo.num_learning_epochs = 1;
    cfg.ppo.num_mini_batches = 1;
    let mut runner = OnPolicyRunner::new(PointMass::new(8, 5), cfg, None).unwrap();
    let log = runner.iterate().unwrap();
    assert_eq!(log.update.num_mini_batches, 1);
    assert!(log.update.kl.abs() < 1e-6, "kl {}", log.update.kl);
    assert_eq!(log.update.clip_fraction, 0.0);
}

/// Detached copies of a parameter list, to compare against after an update.
fn snapshot(params: Vec<(String, Tensor)>) -> Vec<Tensor> {
    params.iter().map(|(_, p)| p.detach().copy()).collect()
}

/// The largest absolute change of any parameter element since `before`.
fn max_delta(before: &[Tensor], after: Vec<(String, Tensor)>) -> f64 {
    before
        .iter()
        .zip(after)
        .map(|(b, (_, a))| (a.detach() - b).abs().max().double_value(&[]))
        .fold(0.0, f64::max)
}

/// `ppo.critic_learning_rate` steps the critic at its own fixed rate and leaves the actor on
/// the schedule's. One update of one mini-batch is one Adam step from zero moments, which moves
/// every parameter with a non-zero gradient by exactly its learning rate.
#[test]
fn critic_learning_rate_applies_to_the_critic_only() {
    tch::set_num_threads(1);
    let largest_change = |critic_lr: Option<f64>| {
        let mut cfg = common::small_config(7);
        cfg.ppo.num_learning_epochs = 1;
        cfg.ppo.num_mini_batches = 1;
        cfg.ppo.schedule = learner::config::LrSchedule::Fixed;
        cfg.ppo.learning_rate = 1e-6;
        cfg.ppo.critic_learning_rate = critic_lr;
        let mut runner = OnPolicyRunner::new(PointMass::new(8, 7), cfg, None).unwrap();
        let actor0 = snapshot(runner.ppo.model.actor_parameters());
        let critic0 = snapshot(runner.ppo.model.critic_parameters());
        runner.iterate().unwrap();
        (
            max_delta(&actor0, runner.ppo.model.actor_parameters()),
            max_delta(&critic0, runner.ppo.model.critic_parameters()),
        )
    };
    let near = |what: &str, got: f64, want: f64, tol: f64| {
        assert!(
            (got - want).abs() < tol,
            "{what} moved {got}, expected {want}"
        );
    };
    let (actor, critic) = largest_change(None);
    near("shared rate: actor", actor, 1e-6, 1e-7);
    near("shared rate: critic", critic, 1e-6, 1e-7);
    let (actor, critic) = largest_change(Some(1e-2));
    near("own critic rate: actor", actor, 1e-6, 1e-7);
    near("own critic rate: critic", critic, 1e-2, 1e-4);
}

/// With `actor_warmup_updates = 2` the first two updates move the critic only and leave the
/// adaptive learning rate where it was; the third moves the actor too.
#[test]
fn actor_warmup_updates_step_the_critic_alone() {
    tch::set_num_threads(1);
    let mut cfg = common::small_config(11);
    cfg.ppo.actor_warmup_updates = 2;
    let lr0 = cfg.ppo.learning_rate;
    let mut runner = OnPolicyRunner::new(PointMass::new(8, 11), cfg, None).unwrap();
    for update in 0..3 {
        let actor = snapshot(runner.ppo.model.actor_parameters());
        let critic = snapshot(runner.ppo.model.critic_parameters());
        runner.iterate().unwrap();
        let (da, dc) = (
            max_delta(&actor, runner.ppo.model.actor_parameters()),
            max_delta(&critic, runner.ppo.model.critic_parameters()),
        );
        assert!(dc > 0.0, "update {update}: the critic did not move");
        if update < 2 {
            assert_eq!(da, 0.0, "update {update}: the actor moved during warm-up");
            assert_eq!(
                runner.ppo.learning_rate, lr0,
                "update {update}: rate changed"
            );
        } else {
            assert!(
                da > 0.0,
                "update {update}: the actor did not move after warm-up"
            );
        }
    }
}

/// `ppo.imitation_coef`: the imitation term pulls the policy's mean toward its rows' labels
/// while PPO trains. Eight iterations on the point mass with λ = 1 leave the mean far nearer
/// the labels than the same run with λ = 0; λ is 0 during the actor's warm-up and a run that
/// asks for the term without rows is refused.
#[test]
fn the_imitation_term_pulls_the_mean_toward_its_labels() {
    use learner::anchor::ImitationAnchor;
    use tch::Kind;
    tch::set_num_threads(1);
    tch::manual_seed(9);
    let env = PointMass::new(64, 4);
    let s = env.spec();
    let rows = 512;
    let obs = Tensor::randn([rows, s.obs_dim as i64], (Kind::Float, Device::Cpu));
    // Labels a point-mass policy would not learn by itself: a fixed push along every axis.
    let act = Tensor::full([rows, s.action_dim as i64], 0.7, (Kind::Float, Device::Cpu));
    let anchor = || {
        ImitationAnchor::new(
            obs.shallow_clone(),
            act.shallow_clone(),
            Tensor::ones([rows], (Kind::Float, Device::Cpu)),
        )
        .unwrap()
    };
    let label_error = |p: &learner::Policy| {
        tch::no_grad(|| (p.action_mean(&obs) - &act).square().mean(Kind::Float)).double_value(&[])
    };
    let run = |coef: f64| {
        let mut cfg = common::small_config(4);
        cfg.ppo.imitation_coef = coef;
        cfg.ppo.actor_warmup_updates = 1;
        let mut runner = OnPolicyRunner::new(PointMass::new(64, 4), cfg, None).unwrap();
        let before = label_error(&runner.ppo.model.policy);
        if coef > 0.0 {
            runner.ppo.set_imitation_anchor(anchor()).unwrap();
        }
        let mut logs = Vec::new();
        runner.learn(8, |l| logs.push(l.update.clone())).unwrap();
        (before, label_error(&runner.ppo.model.policy), logs)
    };
    let (before, off, _) = run(0.0);
    let (_, on, logs) = run(1.0);
    eprintln!("label MSE: start {before:.4}, lambda 0 {off:.4}, lambda 1 {on:.4}");
    assert!(
        on < 0.25 * off && on < 0.25 * before,
        "{before} / {off} / {on}"
    );
    assert_eq!(logs[0].imitation_coef, 0.0, "warm-up: the critic alone");
    assert_eq!(logs[0].imitation_loss, 0.0);
    assert!(logs[1..].iter().all(|u| u.imitation_coef == 1.0));
    assert!(
        logs[7].imitation_loss < 0.5 * logs[1].imitation_loss,
        "{:?}",
        logs.iter().map(|u| u.imitation_loss).collect::<Vec<_>>()
    );

    let mut cfg = common::small_config(4);
    cfg.ppo.imitation_coef = 1.0;
    let mut runner = OnPolicyRunner::new(PointMass::new(8, 4), cfg, None).unwrap();
    let err = runner.learn(1, |_| {}).unwrap_err();
    assert!(err.to_string().contains("no imitation anchor"), "{err}");
}

//! Diagnostic: how much of a policy's pose error is the joints not reaching their targets.
//! Runs a checkpoint's policy on flat evaluation commands (0–2 kg unless given) and, over
//! every tracking window, compares the end effector's error with the error it would have if every arm joint
//! sat at its commanded target (forward kinematics of the targets on the measured base).
//! Also prints the arm joints' mean |target − position| in the window, by the target's height
//! above the base, and the share of window steps with an arm joint in the explicit damping's
//! limit cycle (fast by its velocity, still by its position; `PhysicsConfig::implicit_damping`).
//! (The error over the whole command is `wbc-eval`'s `course.csv`.)
//! `ARM_GAIN=k` multiplies the policy's arm actions by k (clipped to ±1): whether the policy's
//! own gain near the target is what sets how fast it closes the last centimetres.
//! `EXPERT_MIX=b` adds b times the arm resolved-rate expert's arm actions to the policy's
//! (clipped to ±1): whether a model-based feedback term on top of the policy lowers where it
//! settles. `LOCAL_MIX=b` (radius `LOCAL_RADIUS` m, default 0.3) adds only its local law,
//! `sim_core::eval::ArmCorrection` at gain 4b: zero beyond that position error.
//! `TRUNK_MIX=b` adds b times `sim_core::eval::TrunkCorrection`'s leg actions (gain
//! `TRUNK_GAIN`, default 1; CONFIG must have the `trunk_plan` term on): whether legs that carry
//! the trunk toward each command's feet-kept plan let the policy's arm meet the *trunk* class.
//! `TRUNK_REPLACE=1` drops the policy's own leg actions, so the legs follow the plan alone
//! (`TRUNK_ON_ARM=1` and `TRUNK_ON_STEP=1` correct on those classes too; by default only on
//! the *trunk* class; `TRUNK_ARM_GAIN=g` adds the correction's arm part too, the arm heading
//! for the plan's arm joints at gain g; `TRUNK_STATICS=1` leads the leg targets by the sag
//! of each solved configuration's load, `sim_core::task::statics`). `TRUNK_TRACE=1` prints
//! env 0's trunk against its plan every 0.2 s, with its worst foot's slip since the command
//! began. The summary is also given by each command's kinematic class (`sim_core::task::reach`),
//! with where the trunk ended from its plan. `MODEL_ON=trunk` (a list of classes) applies all of
//! the above only on the commands of those classes, the policy's own actions on the rest (needs
//! the `trunk_plan` term on, like `TRUNK_MIX`).
//! Last, the reward the training config pays for what was run, per episode (each weighted term
//! and the total, over the episodes that ended): whether a change that tracks better is also
//! one the reward prefers.
//! `cargo run --release -p learner --example tracking_gap -- CKPT CONFIG [COMMANDS [LO-HI kg]]`
use learner::checkpoint::Checkpoint;
use learner::cluster::RunConfig;
use learner::eval::protocol::{eval_sim_config, MassSpec, Setup};
use learner::eval::PolicyController;
use learner::model::ActorCritic;
use sim_core::eval::{
    self, ArmCorrection, ArmCorrectionConfig, ArmRate, ArmRateConfig, Controller, TrunkCorrection,
    TrunkCorrectionConfig,
};
use sim_core::task::ik::{self, ee_in_base};
use sim_core::task::keypoints::pose_error;
use sim_core::task::reach::{Need, ReachSolver};
use sim_core::task::rewards::TERM_NAMES;
use sim_core::task::PoseTrackingEnv;
use tch::Device;

#[derive(Default, Clone)]
struct Sums {
    n: usize,
    pos: f64,
    ori: f64,
    pos_int: f64,
    ori_int: f64,
    fk_check: f64,
    lag: [f64; 6],
    /// Window steps with an arm joint in the explicit damping's limit cycle: reported faster
    /// than 0.5 rad/s while it moved less than a fifth of that over the control step.
    chatter: usize,
}

impl Sums {
    fn merge(&mut self, o: &Sums) {
        self.n += o.n;
        self.pos += o.pos;
        self.ori += o.ori;
        self.pos_int += o.pos_int;
        self.ori_int += o.ori_int;
        self.fk_check += o.fk_check;
        self.chatter += o.chatter;
        self.lag.iter_mut().zip(o.lag).for_each(|(a, b)| *a += b);
    }
}

struct Diag {
    policy: PolicyController,
    arm: std::ops::Range<usize>,
    window_from: usize,
    /// Factor on the policy's arm actions (`ARM_GAIN`, 1 = as trained).
    arm_gain: f32,
    /// Controllers whose arm actions are added (`EXPERT_MIX`, `LOCAL_MIX`), with their factors.
    added: Vec<(Box<dyn Controller>, f32)>,
    /// Controllers whose leg actions are added (`TRUNK_MIX`), with their factors.
    legs_added: Vec<(Box<dyn Controller>, f32)>,
    /// Whether those replace the policy's own leg actions (`TRUNK_REPLACE=1`).
    legs_replaced: bool,
    /// The classes the changes above act on (`MODEL_ON=trunk,step`; all when unset): on the
    /// other commands the policy's own actions run unchanged.
    model_on: Option<Vec<Need>>,
    /// The policy's own actions, for the commands outside `model_on`.
    own: Vec<f32>,
    /// Whether to print env 0's trunk against its plan (`TRUNK_TRACE=1`).
    trace: bool,
    /// Env 0's feet (world) at its command's start, for the trace's slip.
    feet0: Vec<nalgebra::Point3<f64>>,
    buf: Vec<f32>,
    /// Each env's joints at the previous control step (for the chatter count).
    prev_q: Vec<Vec<f64>>,
    /// By the target's height above the base origin: < 0.2, 0.2–0.6, ≥ 0.6 m.
    bins: Vec<Sums>,
}

impl Controller for Diag {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let (n, ad) = (env.num_envs(), env.action_dim());
        let robot = &env.shared.robot;
        let dt = env.control_dt();
        self.prev_q.resize(n, Vec::new());
        for i in 0..n {
            let s = env.sim(i).state();
            let prev = std::mem::replace(&mut self.prev_q[i], s.q.clone());
            // The state after the last step, with the targets that step applied.
            if env.command_step(i) <= self.window_from || prev.is_empty() {
                continue;
            }
            let chatters = self.arm.clone().any(|j| {
                s.qd[j].abs() > 0.5 && (s.q[j] - prev[j]).abs() < 0.2 * s.qd[j].abs() * dt
            });
            let base = s.base_pose();
            let target = env.target(i);
            let fk = base * ee_in_base(robot, &s.q);
            let intended = base * ee_in_base(robot, env.joint_targets(i));
            let (p, o) = pose_error(&s.ee_pose, &target);
            let (pi, oi) = pose_error(&intended, &target);
            let h = (base.inverse() * target).translation.z;
            let b = if h < 0.2 {
                0
            } else if h < 0.6 {
                1
            } else {
                2
            };
            let sum = &mut self.bins[b];
            sum.n += 1;
            sum.pos += p;
            sum.ori += o.to_degrees();
            sum.pos_int += pi;
            sum.ori_int += oi.to_degrees();
            sum.fk_check += pose_error(&fk, &s.ee_pose).0;
            sum.chatter += chatters as usize;
            for (k, j) in self.arm.clone().enumerate() {
                sum.lag[k] += (env.joint_targets(i)[j] - s.q[j]).abs();
            }
        }
        if self.trace {
            // Env 0's trunk against its plan, every 0.2 s (`TRUNK_TRACE=1`).
            if let (Some(plan), Some(need)) = (env.trunk_plan(0), env.trunk_plan_need(0)) {
                let k = env.command_step(0);
                let s = env.sim(0).state();
                let feet: Vec<_> = ik::feet_in_base(robot, &ik::foot_frames(robot), &s.q)
                    .into_iter()
                    .map(|p| s.base_pose() * nalgebra::Point3::from(p))
                    .collect();
                if k == 0 {
                    self.feet0 = feet.clone();
                }
                let slip = feet
                    .iter()
                    .zip(&self.feet0)
                    .map(|(a, b)| (a - b).xy().norm())
                    .fold(0.0, f64::max);
                if k.is_multiple_of(10) {
                    let off = s.base_pose().inverse() * plan;
                    let (p, o) = pose_error(&s.ee_pose, &env.target(0));
                    eprintln!(
                        "trace cmd {} step {k} {}: trunk off plan {:.3} m {:.1} deg ({:+.3} {:+.3} {:+.3}); ee {:.3} m {:.1} deg; base z {:.3}; worst foot slip {:.3} m",
                        env.command_index(0),
                        need.name(),
                        off.translation.vector.norm(),
                        off.rotation.angle().to_degrees(),
                        off.translation.x,
                        off.translation.y,
                        off.translation.z,
                        p,
                        o.to_degrees(),
                        s.base_pos.z,
                        slip
                    );
                }
            }
        }
        self.policy.act(env, actions);
        if self.model_on.is_some() {
            self.own.clear();
            self.own.extend_from_slice(actions);
        }
        if self.arm_gain != 1.0 {
            for a in actions.chunks_mut(ad) {
                for v in &mut a[self.arm.clone()] {
                    *v = (*v * self.arm_gain).clamp(-1.0, 1.0);
                }
            }
        }
        // Controllers whose arm actions are added to the policy's, each times its factor.
        for (extra, b) in &mut self.added {
            self.buf.resize(actions.len(), 0.0);
            extra.act(env, &mut self.buf);
            for (a, e) in actions.chunks_mut(ad).zip(self.buf.chunks(ad)) {
                for j in self.arm.clone() {
                    a[j] = (a[j] + *b * e[j]).clamp(-1.0, 1.0);
                }
            }
        }
        for (extra, b) in &mut self.legs_added {
            self.buf.resize(actions.len(), 0.0);
            extra.act(env, &mut self.buf);
            for (a, e) in actions.chunks_mut(ad).zip(self.buf.chunks(ad)) {
                for j in 0..self.arm.start {
                    let own = if self.legs_replaced { 0.0 } else { a[j] };
                    a[j] = (own + *b * e[j]).clamp(-1.0, 1.0);
                }
                // The arm's part, where it has one (`TRUNK_ARM_GAIN`).
                for j in self.arm.clone().filter(|&j| e[j] != 0.0) {
                    a[j] = (a[j] + *b * e[j]).clamp(-1.0, 1.0);
                }
            }
        }
        if let Some(on) = &self.model_on {
            for (i, (a, own)) in actions.chunks_mut(ad).zip(self.own.chunks(ad)).enumerate() {
                if !env
                    .trunk_plan_need(i)
                    .is_some_and(|need| on.contains(&need))
                {
                    a.copy_from_slice(own);
                }
            }
        }
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ckpt = Checkpoint::load(std::path::Path::new(&args[1]), Device::Cpu)?;
    let config =
        RunConfig::from_file(std::path::Path::new(&args[2])).map_err(anyhow::Error::msg)?;
    let n_cmd: usize = args.get(3).map_or(128, |s| s.parse().unwrap());
    let (lo, hi): (f64, f64) = match args.get(4) {
        Some(r) => {
            let (a, b) = r.split_once('-').expect("MASSES: LO-HI [kg]");
            (a.parse()?, b.parse()?)
        }
        None => (0.0, 2.0),
    };
    let ac = ActorCritic::from_checkpoint(&ckpt, Device::Cpu)?;
    let sim = eval_sim_config(&config.sim, &Setup::Flat, MassSpec::Uniform(lo, hi));
    let assets = sim.assets().map_err(anyhow::Error::msg)?;
    let envs = 32;
    let mut env = sim.make_env(&assets, envs, 0).map_err(anyhow::Error::msg)?;
    // The held-out commands (`wbc-eval --seed 1`) unless `SEED` says otherwise.
    let seed = std::env::var("SEED").map_or(Ok(1), |v| v.parse())?;
    let commands = eval::command_set(&env.shared.workspace, &sim.task.commands, n_cmd, seed);
    let t = &sim.task;
    let dt = env.control_dt();
    let window_from = ((t.command_period - t.tracking_window) / dt).round() as usize;
    let mut diag = Diag {
        policy: PolicyController::new(&ac.policy).map_err(anyhow::Error::msg)?,
        arm: env.shared.robot.group("arm"),
        window_from,
        arm_gain: std::env::var("ARM_GAIN").map_or(Ok(1.0), |v| v.parse())?,
        added: Vec::new(),
        legs_added: Vec::new(),
        legs_replaced: std::env::var("TRUNK_REPLACE").is_ok_and(|v| v == "1"),
        model_on: match std::env::var("MODEL_ON") {
            Ok(list) => Some(
                list.split(',')
                    .map(|c| {
                        Need::ALL
                            .into_iter()
                            .find(|n| n.name() == c)
                            .ok_or_else(|| {
                                anyhow::anyhow!("MODEL_ON: unknown class {c:?} (arm, trunk, step)")
                            })
                    })
                    .collect::<anyhow::Result<_>>()?,
            ),
            Err(_) => None,
        },
        own: Vec::new(),
        trace: std::env::var("TRUNK_TRACE").is_ok_and(|v| v == "1"),
        feet0: Vec::new(),
        buf: Vec::new(),
        prev_q: Vec::new(),
        bins: vec![Sums::default(); 3],
    };
    if let Ok(b) = std::env::var("EXPERT_MIX") {
        let expert = ArmRate::new(envs, ArmRateConfig::default());
        diag.added.push((Box::new(expert), b.parse()?));
    }
    if let Ok(b) = std::env::var("LOCAL_MIX") {
        let config = ArmCorrectionConfig {
            gain: 4.0 * b.parse::<f64>()?,
            radius: std::env::var("LOCAL_RADIUS").map_or(Ok(0.3), |r| r.parse())?,
            ..Default::default()
        };
        let local = ArmCorrection::new(&env, config).map_err(anyhow::Error::msg)?;
        diag.added.push((Box::new(local), 1.0));
    }
    if let Ok(b) = std::env::var("TRUNK_MIX") {
        let config = TrunkCorrectionConfig {
            gain: std::env::var("TRUNK_GAIN")
                .map_or(Ok(TrunkCorrectionConfig::default().gain), |r| r.parse())?,
            on_step: std::env::var("TRUNK_ON_STEP").is_ok_and(|v| v == "1"),
            on_arm: std::env::var("TRUNK_ON_ARM").is_ok_and(|v| v == "1"),
            arm_gain: std::env::var("TRUNK_ARM_GAIN").map_or(Ok(0.0), |r| r.parse())?,
            statics: std::env::var("TRUNK_STATICS").is_ok_and(|v| v == "1"),
        };
        let trunk = TrunkCorrection::new(&env, config).map_err(anyhow::Error::msg)?;
        diag.legs_added.push((Box::new(trunk), b.parse()?));
    }
    let rec = eval::run(&mut env, &mut diag, &commands, |_, _| {});
    println!("policy: {:?}", eval::summarize(&rec));
    let needs = ReachSolver::new(env.shared.robot.clone(), &sim.task.commands).need_all(&commands);
    for need in Need::ALL {
        let of: Vec<_> = rec
            .iter()
            .filter(|r| r.id.is_some_and(|k| needs[k] == need))
            .cloned()
            .collect();
        let s = eval::summarize(&of);
        // Where the trunk ended from its plan (configs with the `trunk_plan` term on).
        let ends: Vec<(f64, f64)> = of
            .iter()
            .filter_map(|r| r.window.and_then(|w| w.trunk_plan_last))
            .collect();
        let plan = if ends.is_empty() {
            String::new()
        } else {
            let n = ends.len() as f64;
            format!(
                "; trunk from its plan at the end {:.2} cm / {:.2} deg",
                100.0 * ends.iter().map(|e| e.0).sum::<f64>() / n,
                ends.iter().map(|e| e.1).sum::<f64>() / n
            )
        };
        println!(
            "class {:>5} ({} commands): pos {:.2} cm / ori {:.2} deg, failed {}, within 5 cm & 10 deg {:.1} %{plan}",
            need.name(),
            of.len(),
            s.pos_mean_cm,
            s.ori_mean_deg,
            s.failed,
            100.0 * s.success,
        );
    }
    let names = ["target z < 0.2 m", "0.2-0.6 m", ">= 0.6 m"];
    let mut all = Sums::default();
    for (name, s) in names.iter().zip(&diag.bins) {
        report(name, s);
        all.merge(s);
    }
    report("all", &all);
    let episodes = env.drain_finished();
    let n = episodes.len().max(1) as f64;
    let mut terms = [0.0; TERM_NAMES.len()];
    for e in &episodes {
        for (t, v) in terms.iter_mut().zip(e.reward_terms) {
            *t += v / n;
        }
    }
    let totals: Vec<f64> = episodes
        .iter()
        .map(|e| e.reward_terms.iter().sum())
        .collect();
    let mean = totals.iter().sum::<f64>() / n;
    let sd = (totals.iter().map(|t| (t - mean).powi(2)).sum::<f64>() / n).sqrt();
    let named: Vec<String> = TERM_NAMES
        .iter()
        .zip(terms)
        .map(|(k, v)| format!("{k} {v:.3}"))
        .collect();
    println!(
        "reward per episode over {} episodes: {mean:.3}, sd {sd:.3} ({})",
        episodes.len(),
        named.join(", ")
    );
    Ok(())
}

fn report(name: &str, s: &Sums) {
    let n = s.n.max(1) as f64;
    let lag: Vec<String> = s.lag.iter().map(|l| format!("{:.3}", l / n)).collect();
    println!(
        "{name:>18} ({:>6} window steps): measured {:.2} cm / {:.2} deg, at the targets {:.2} cm / {:.2} deg; \
         fk check {:.3} cm; arm |target-q| [rad] {}; arm chattering {:.1} % of steps",
        s.n,
        100.0 * s.pos / n,
        s.ori / n,
        100.0 * s.pos_int / n,
        s.ori_int / n,
        100.0 * s.fk_check / n,
        lag.join(" "),
        100.0 * s.chatter as f64 / n
    );
}

//! Diagnostic: runs a checkpoint's policy on flat evaluation commands and, at every step,
//! labels the state with the resolved-rate arm expert: per-joint RMS of (policy - expert), the
//! label's own RMS, split by keypoint error, and the mean keypoint error over command time.
//! `cargo run --release -p learner --example imitation_gap -- CKPT CONFIG [COMMANDS]`
use learner::checkpoint::Checkpoint;
use learner::cluster::RunConfig;
use learner::eval::protocol::{eval_sim_config, MassSpec, Setup};
use learner::model::ActorCritic;
use sim_core::eval::{self, ArmRate, ArmRateConfig, Controller};
use sim_core::task::observation::ObsGroup;
use sim_core::task::PoseTrackingEnv;
use tch::{Device, Kind, Tensor};

struct Diag<'a> {
    policy: &'a learner::model::Policy,
    expert: ArmRate,
    labels: Vec<f32>,
    /// [bin][joint] (sum sq diff, sum sq label, count)
    stats: Vec<Vec<(f64, f64, usize)>>,
    /// by command step / 10: (sum kp err, count)
    course: Vec<(f64, usize)>,
}

const BINS: [f64; 4] = [0.05, 0.15, 0.4, f64::INFINITY];

impl Controller for Diag<'_> {
    fn act(&mut self, env: &PoseTrackingEnv, actions: &mut [f32]) {
        let (n, od, ad) = (env.num_envs(), env.obs_dim(), env.action_dim());
        let obs = Tensor::from_slice(env.observations()).view([n as i64, od as i64]);
        self.policy
            .act_inference(&obs)
            .to_kind(Kind::Float)
            .contiguous()
            .copy_data(actions, n * ad);
        self.labels.resize(n * ad, 0.0);
        self.expert.act(env, &mut self.labels);
        let at = env
            .policy_layout()
            .offset(ObsGroup::KeypointError)
            .expect("the pose-tracking layout has the keypoint error");
        for i in 0..n {
            let o = &env.observations()[i * od..(i + 1) * od];
            // By its offset: a layout with the near channel has that last, not the raw error.
            let kp = &o[at..at + 9];
            let err = (0..3)
                .map(|k| {
                    (kp[3 * k].powi(2) + kp[3 * k + 1].powi(2) + kp[3 * k + 2].powi(2)).sqrt()
                        as f64
                })
                .sum::<f64>()
                / 3.0;
            let b = BINS.iter().position(|&x| err < x).unwrap();
            for j in 0..ad {
                let (a, l) = (actions[i * ad + j] as f64, self.labels[i * ad + j] as f64);
                let s = &mut self.stats[b][j];
                s.0 += (a.clamp(-1.0, 1.0) - l).powi(2);
                s.1 += l * l;
                s.2 += 1;
            }
            let c = env.command_step(i) / 10;
            if c < self.course.len() {
                self.course[c].0 += err;
                self.course[c].1 += 1;
            }
        }
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let ckpt = Checkpoint::load(std::path::Path::new(&args[1]), Device::Cpu)?;
    let config =
        RunConfig::from_file(std::path::Path::new(&args[2])).map_err(anyhow::Error::msg)?;
    let n_cmd: usize = args.get(3).map_or(64, |s| s.parse().unwrap());
    let ac = ActorCritic::from_checkpoint(&ckpt, Device::Cpu)?;
    let sim = eval_sim_config(&config.sim, &Setup::Flat, MassSpec::Uniform(0.0, 2.0));
    let assets = sim.assets().map_err(anyhow::Error::msg)?;
    let envs = 16;
    let mut env = sim.make_env(&assets, envs, 0).map_err(anyhow::Error::msg)?;
    let commands = eval::command_set(&env.shared.workspace, &sim.task.commands, n_cmd, 0);
    let ad = env.action_dim();
    let mut diag = Diag {
        policy: &ac.policy,
        expert: ArmRate::new(envs, ArmRateConfig::default()),
        labels: Vec::new(),
        stats: vec![vec![(0.0, 0.0, 0); ad]; BINS.len()],
        course: vec![(0.0, 0); 20],
    };
    let rec = eval::run(&mut env, &mut diag, &commands, |_, _| {});
    println!("policy: {:?}", eval::summarize(&rec));
    for (b, row) in diag.stats.iter().enumerate() {
        let cnt = row[0].2.max(1) as f64;
        let diff: Vec<String> = row
            .iter()
            .map(|s| format!("{:.2}", (s.0 / cnt).sqrt()))
            .collect();
        let lab: Vec<String> = row
            .iter()
            .map(|s| format!("{:.2}", (s.1 / cnt).sqrt()))
            .collect();
        println!(
            "kp err < {:.2} m ({} samples)\n  rms(policy-label) {}\n  rms(label)        {}",
            BINS[b],
            row[0].2,
            diff.join(" "),
            lab.join(" ")
        );
    }
    let course: Vec<String> = diag
        .course
        .iter()
        .map(|c| format!("{:.3}", c.0 / c.1.max(1) as f64))
        .collect();
    println!("mean kp error by 0.2 s of command: {}", course.join(" "));
    let mut env = sim.make_env(&assets, envs, 0).map_err(anyhow::Error::msg)?;
    let mut ex = ArmRate::new(envs, ArmRateConfig::default());
    let rec = eval::run(&mut env, &mut ex, &commands, |_, _| {});
    println!("expert: {:?}", eval::summarize(&rec));
    // Other near zones (position [m], orientation [rad]) for the expert alone.
    for zone in std::env::var("NEAR_ZONES")
        .unwrap_or_default()
        .split_whitespace()
    {
        let (p, r) = zone.split_once(',').expect("NEAR_ZONES: \"P,R P,R ...\"");
        let config = ArmRateConfig {
            near_pos: p.parse()?,
            near_rot: r.parse()?,
            ..ArmRateConfig::default()
        };
        let mut env = sim.make_env(&assets, envs, 0).map_err(anyhow::Error::msg)?;
        let mut ex = ArmRate::new(envs, config);
        let rec = eval::run(&mut env, &mut ex, &commands, |_, _| {});
        println!("expert near {zone}: {:?}", eval::summarize(&rec));
    }
    Ok(())
}

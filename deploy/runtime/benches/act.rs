//! One `Policy::act` (observation + MLP + clip/scale) on one core, for the smoke network
//! [64, 64] and the real one [512, 256, 128] (random weights, ALMA sizes: 54 → 18, observation
//! normaliser on, elu). Prints one JSON line per (network, what).
//!
//!     cargo bench -p wbc-deploy [--bench act]        # taskset -c N cargo bench ... to pin
use std::hint::black_box;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;

use wbc_deploy::{Policy, Pose, Quat};

const WARMUP: usize = 2_000;
const ITERS: usize = 20_000;

fn summary(name: &str, hidden: &[usize], what: &str, mut ns: Vec<f64>) {
    ns.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] / 1e3;
    let mean = ns.iter().sum::<f64>() / ns.len() as f64 / 1e3;
    println!(
        "{{\"bench\":\"wbc_deploy::{what}\",\"network\":\"{name}\",\"hidden\":{hidden:?},\"iters\":{},\"mean_us\":{mean:.3},\"min_us\":{:.3},\"p50_us\":{:.3},\"p99_us\":{:.3},\"max_us\":{:.3},\"threads\":1}}",
        ns.len(),
        ns[0] / 1e3,
        q(0.5),
        q(0.99),
        ns.last().unwrap() / 1e3
    );
}

fn time(mut f: impl FnMut(usize)) -> Vec<f64> {
    for i in 0..WARMUP {
        f(i);
    }
    (0..ITERS)
        .map(|i| {
            let t = Instant::now();
            f(i);
            t.elapsed().as_nanos() as f64
        })
        .collect()
}

fn bench(name: &str, hidden: &[usize]) {
    let dir = common::temp_dir(&format!("bench-{name}"));
    common::RandomBundle::alma_like(hidden).write(&dir);
    let mut policy = Policy::load(&dir).unwrap();
    let mut state = policy.new_state();
    state
        .joint_pos
        .copy_from_slice(policy.default_joint_positions());
    state.base_pose = Pose::new([0.0, 0.0, 0.6], Quat::IDENTITY);
    state.ee_pose = Pose::new([0.6, 0.0, 0.9], Quat::IDENTITY);
    state.ee_target = Pose::new([0.8, 0.1, 0.7], Quat::from_wxyz([0.9, 0.1, 0.3, 0.0]));

    let act = time(|i| {
        state.base_ang_vel[0] = (i % 100) as f64 * 1e-3;
        black_box(policy.act(black_box(&state)));
    });
    summary(name, hidden, "act", act);

    let obs = policy.last_observation().to_vec();
    let mut out = vec![0f32; policy.action_dim()];
    let fwd = time(|_| policy.forward(black_box(&obs), black_box(&mut out)));
    summary(name, hidden, "forward", fwd);

    let prev = vec![0.1; policy.action_dim()];
    let mut o = vec![0f32; policy.obs_dim()];
    let ob = time(|_| {
        black_box(policy.observation(black_box(&state), &prev, &mut o));
    });
    summary(name, hidden, "observation", ob);
}

fn main() {
    // `cargo bench` passes --bench; filters are not supported (two networks only).
    bench("smoke", &[64, 64]);
    bench("real", &[512, 256, 128]);
}

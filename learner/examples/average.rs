//! Experiment: the mean of several checkpoints' weights (stochastic weight averaging over a
//! run's late checkpoints). If PPO's last iterations jitter about an optimum (gradient noise at
//! 12 288 samples an iteration), their average sits nearer it than any one of them.
//! Float tensors of the model are averaged (observation normalisers included); the meta, the
//! Adam moments and the env state are the last checkpoint's.
//! `cargo run --release -p learner --example average -- OUT CKPT CKPT...`
use learner::checkpoint::{write_atomic, Checkpoint};
use tch::{Device, Kind};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 4, "usage: average OUT CKPT CKPT...");
    let mut ckpts = args[2..]
        .iter()
        .map(|p| Checkpoint::load(std::path::Path::new(p), Device::Cpu))
        .collect::<Result<Vec<_>, _>>()?;
    // The last one is the base the others are added to.
    let mut out = ckpts.pop().expect("at least two checkpoints");
    let k = (ckpts.len() + 1) as f64;
    for (name, t) in &mut out.model {
        if !matches!(t.kind(), Kind::Float | Kind::Double) {
            continue;
        }
        let mut sum = t.copy();
        for c in &ckpts {
            let (n, u) = c
                .model
                .iter()
                .find(|(n, _)| n == name)
                .ok_or_else(|| anyhow::anyhow!("{name} missing from a checkpoint"))?;
            anyhow::ensure!(u.size() == t.size(), "{n}: shapes differ");
            sum += u;
        }
        *t = sum / k;
    }
    write_atomic(std::path::Path::new(&args[1]), &out.to_bytes()?)?;
    println!("wrote {} (the mean of {} checkpoints)", args[1], k);
    Ok(())
}

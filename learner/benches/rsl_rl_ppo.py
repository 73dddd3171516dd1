"""Times rsl_rl's PPO learning phase (compute_returns + update, what rsl_rl's runner reports as
`learn_time`) with the Isaac Lab ANYmal-D settings, on storage filled with random data through
the algorithm's own act/process_env_step path. Prints one JSON line (or, with --serve, one per
"go" line read from stdin, which is how learner-bench interleaves the two implementations).

Installs rsl-rl-lib into the running interpreter if missing. Run by `learner-bench`, or:
    .venv/bin/python learner/benches/rsl_rl_ppo.py --threads 2
"""
import argparse
import importlib.metadata
import json
import subprocess
import sys
import time


def ensure_rsl_rl():
    try:
        import rsl_rl  # noqa: F401
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", "rsl-rl-lib"])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=24)
    p.add_argument("--obs-dim", type=int, default=54)
    p.add_argument("--actions", type=int, default=18)
    p.add_argument("--hidden", default="512,256,128")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--warmup", type=int, default=1)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--serve", action="store_true", help="time one learning phase per 'go' line on stdin")
    a = p.parse_args()

    ensure_rsl_rl()
    import torch
    from tensordict import TensorDict
    from rsl_rl.algorithms import PPO
    from rsl_rl.models import MLPModel
    from rsl_rl.storage import RolloutStorage

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    hidden = [int(h) for h in a.hidden.split(",")]
    n, t_steps = a.num_envs, a.steps

    def random_obs():
        return TensorDict({"policy": torch.randn(n, a.obs_dim)}, batch_size=[n])

    obs = random_obs()
    groups = {"actor": ["policy"], "critic": ["policy"]}
    actor = MLPModel(
        obs, groups, "actor", a.actions, hidden_dims=hidden, activation="elu", obs_normalization=False,
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar"},
    )
    critic = MLPModel(obs, groups, "critic", 1, hidden_dims=hidden, activation="elu", obs_normalization=False)
    storage = RolloutStorage("rl", n, t_steps, obs, [a.actions], device="cpu")
    alg = PPO(
        actor, critic, storage,
        num_learning_epochs=5, num_mini_batches=4, clip_param=0.2, gamma=0.99, lam=0.95,
        value_loss_coef=1.0, entropy_coef=0.005, learning_rate=1e-3, max_grad_norm=1.0,
        use_clipped_value_loss=True, schedule="adaptive", desired_kl=0.01, device="cpu",
    )
    alg.train_mode()

    with torch.inference_mode():
        for _ in range(t_steps):
            alg.act(obs)
            obs = random_obs()
            rewards = torch.randn(n)
            dones = torch.rand(n) < 1.0 / 250
            time_outs = (torch.rand(n) < 0.5) & dones
            alg.process_env_step(obs, rewards, dones, {"time_outs": time_outs})

    def learn_once():
        t0 = time.perf_counter()
        with torch.inference_mode():
            alg.compute_returns(obs)
        t1 = time.perf_counter()
        alg.update()
        t2 = time.perf_counter()
        return t2 - t0, t2 - t1

    info = {
        "impl": "rsl_rl",
        "rsl_rl_version": importlib.metadata.version("rsl-rl-lib"),
        "torch_version": torch.__version__,
        "threads": torch.get_num_threads(),
        "samples": n * t_steps,
    }
    if a.serve:
        # Interleaved timing driven by learner-bench: one learning phase per "go" line, so that
        # both implementations see the same machine load.
        print(json.dumps({"ready": True, **info}), flush=True)
        for line in sys.stdin:
            if line.strip() != "go":
                break
            learn, upd = learn_once()
            print(json.dumps({"learn_s": learn, "update_only_s": upd}), flush=True)
        return

    times, update_only = [], []
    for k in range(a.warmup + a.repeats):
        learn, upd = learn_once()
        if k >= a.warmup:
            times.append(learn)
            update_only.append(upd)
    print(json.dumps({
        **info,
        "learn_s": times,
        "learn_mean_s": sum(times) / len(times),
        "learn_min_s": min(times),
        "update_only_mean_s": sum(update_only) / len(update_only),
    }))


if __name__ == "__main__":
    main()

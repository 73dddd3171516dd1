"""Writes expected.json for one exported bundle: random observations, the TorchScript policy's
mean actions for them (torch.jit.load(policy.pt), the reference a Python stack would run), and
the same weights evaluated with torch.nn.functional under every activation the learner knows
(so the Rust runtime is checked against torch for all of them, not only the bundle's own).

usage: expected.py EXPORT_DIR OUT.json [N] [SEED]
(A bundle without its TorchScript file gets "torchscript": null and only the functional outputs.)
"""
import json
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import load_file

ACTIVATIONS = {
    "elu": F.elu,
    "selu": F.selu,
    "relu": F.relu,
    "leaky_relu": F.leaky_relu,
    "tanh": torch.tanh,
    "sigmoid": torch.sigmoid,
}


def f32_list(a):
    # Shortest decimal that round-trips each float32.
    return [[float(str(np.float32(v))) for v in row] for row in a]


def main():
    export, out = sys.argv[1:3]
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 16
    seed = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    manifest = json.load(open(f"{export}/manifest.json"))
    net = manifest["network"]
    rng = np.random.default_rng(seed)
    obs = (rng.standard_normal((n, net["obs_dim"])) * 1.5).astype(np.float32)
    x = torch.from_numpy(obs)

    torch.set_num_threads(1)
    ts_path = f"{export}/{manifest['files']['torchscript']}"
    ts = None
    if os.path.exists(ts_path):
        module = torch.jit.load(ts_path)
        module.eval()
        with torch.no_grad():
            ts = module(x)

    w = load_file(f"{export}/{manifest['files']['weights']}")
    layers = len(net["hidden_dims"]) + 1
    by_activation = {}
    with torch.no_grad():
        for name, act in ACTIVATIONS.items():
            h = x
            eps = net["obs_normalization_eps"]
            if eps is not None:
                h = (h - w["obs_norm.mean"]) / (w["obs_norm.std"] + eps)
            for i in range(layers):
                h = F.linear(h, w[f"actor.{2 * i}.weight"], w[f"actor.{2 * i}.bias"])
                if i < layers - 1:
                    h = act(h)
            by_activation[name] = h
    own = float("nan")
    if ts is not None:
        own = (by_activation[net["activation"]] - ts).abs().max().item()
        assert own <= 1e-6, f"functional {net['activation']} differs from TorchScript by {own}"

    json.dump(
        {
            "torch_version": torch.__version__,
            "seed": seed,
            "activation": net["activation"],
            "obs": f32_list(obs),
            "torchscript": None if ts is None else f32_list(ts.numpy()),
            "by_activation": {k: f32_list(v.numpy()) for k, v in by_activation.items()},
        },
        open(out, "w"),
        separators=(",", ":"),
    )
    check = "no TorchScript file" if ts is None else f"functional vs TorchScript {own:.2e}"
    print(f"{out}: {n} observations, {check}")


if __name__ == "__main__":
    main()

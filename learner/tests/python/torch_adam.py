"""Reference for the Rust Adam: applies torch.optim.Adam to given parameters with a given
sequence of gradients and learning rates.

stdin: {"params": [[...], ...], "grads": [[[...], ...], ...], "lrs": [...], "betas": [b1, b2], "eps": e}
stdout: {"params": [[...], ...]} after all steps (float32 values as floats).
"""
import json
import sys

import torch

spec = json.load(sys.stdin)
params = [torch.nn.Parameter(torch.tensor(p, dtype=torch.float32)) for p in spec["params"]]
opt = torch.optim.Adam(params, lr=spec["lrs"][0], betas=tuple(spec["betas"]), eps=spec["eps"], foreach=False)
for grads, lr in zip(spec["grads"], spec["lrs"]):
    for g in opt.param_groups:
        g["lr"] = lr
    for p, g in zip(params, grads):
        p.grad = torch.tensor(g, dtype=torch.float32)
    opt.step()
print(json.dumps({"params": [p.detach().tolist() for p in params]}))

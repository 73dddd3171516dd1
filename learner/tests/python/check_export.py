"""Loads a learner deployment bundle with the tools a robot stack would use and compares their
actions against the Rust actions for the same observations.

usage: check_export.py BUNDLE_DIR OBS.f32 ACTIONS.f32 N OBS_DIM ACT_DIM
Prints one JSON line; exits 1 if any path differs by more than 1e-5.
"""
import json
import sys

import numpy as np
import onnx
import onnxruntime as ort
import torch
from safetensors.numpy import load_file

TOL = 1e-5


def activation(name, x):
    if name == "elu":
        return np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
    if name == "relu":
        return np.maximum(x, 0)
    if name == "tanh":
        return np.tanh(x)
    if name == "leaky_relu":
        return np.where(x > 0, x, 0.01 * x)
    if name == "sigmoid":
        return 1 / (1 + np.exp(-x))
    if name == "selu":
        a, s = 1.6732632423543772, 1.0507009873554805
        return s * np.where(x > 0, x, a * np.expm1(np.minimum(x, 0)))
    raise ValueError(name)


def main():
    bundle, obs_path, act_path = sys.argv[1:4]
    n, obs_dim, act_dim = map(int, sys.argv[4:7])
    obs = np.fromfile(obs_path, dtype="<f4").reshape(n, obs_dim)
    expected = np.fromfile(act_path, dtype="<f4").reshape(n, act_dim)
    manifest = json.load(open(f"{bundle}/manifest.json"))
    net = manifest["network"]
    assert net["obs_dim"] == obs_dim and net["action_dim"] == act_dim, net
    assert sum(g["size"] for g in manifest["observation_layout"]) == obs_dim
    assert len(manifest["joint_names"]) == act_dim
    assert len(manifest["training_config_hash"]) == 64

    # TorchScript, as a Python deployment stack would load it.
    module = torch.jit.load(f"{bundle}/{manifest['files']['torchscript']}")
    module.eval()
    with torch.no_grad():
        ts = module(torch.from_numpy(obs)).numpy()
        # Batch size is dynamic.
        ts_one = module(torch.from_numpy(obs[:1])).numpy()

    # ONNX: structural check, then onnxruntime.
    model = onnx.load(f"{bundle}/{manifest['files']['onnx']}")
    onnx.checker.check_model(model, full_check=True)
    ops = [node.op_type for node in model.graph.node]
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    ox = sess.run([net["output_name"]], {net["input_name"]: obs})[0]

    # safetensors weights, evaluated by hand in numpy (float64).
    w = load_file(f"{bundle}/{manifest['files']['weights']}")
    x = obs.astype(np.float64)
    if net["obs_normalization_eps"] is not None:
        x = (x - w["obs_norm.mean"]) / (w["obs_norm.std"] + net["obs_normalization_eps"])
    layers = len(net["hidden_dims"]) + 1
    for i in range(layers):
        x = x @ w[f"actor.{2 * i}.weight"].T.astype(np.float64) + w[f"actor.{2 * i}.bias"]
        if i < layers - 1:
            x = activation(net["activation"], x)

    report = {
        "torchscript_max_abs": float(np.abs(ts - expected).max()),
        "torchscript_batch1_max_abs": float(np.abs(ts_one - expected[:1]).max()),
        "onnx_max_abs": float(np.abs(ox - expected).max()),
        "numpy_max_abs": float(np.abs(x - expected).max()),
        "onnx_ops": ops,
        "opset": [o.version for o in model.opset_import],
        "safetensors_names": sorted(w.keys()),
    }
    print(json.dumps(report))
    worst = max(v for k, v in report.items() if k.endswith("max_abs"))
    sys.exit(0 if worst <= TOL else 1)


if __name__ == "__main__":
    main()

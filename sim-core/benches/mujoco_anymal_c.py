"""MuJoCo peer for the physics benchmark: ANYmal C (12 joints) standing, one thread.

Usage: python mujoco_anymal_c.py MODEL_DIR [--quick]; prints one JSON object per ground type.
The height field is filled with uniform heights in +-5 cm (seed 0) and the base starts 5 cm
higher, as in the reference measurement described in mujoco/SOURCE.md.
"""
import json
import os
import statistics
import sys
import time

import mujoco
import numpy as np

STAND = {"z": 0.56, "hfe": 0.5236, "kfe": -0.7854}


def standing(model, data, lift):
    mujoco.mj_resetData(model, data)
    data.qpos[2] = STAND["z"] + lift
    # qpos: 7 free-joint coordinates, then LF, RF, LH, RH x (HAA, HFE, KFE).
    for leg in range(4):
        front = leg < 2
        base = 7 + 3 * leg
        data.qpos[base + 1] = STAND["hfe"] if front else -STAND["hfe"]
        data.qpos[base + 2] = STAND["kfe"] if front else -STAND["kfe"]
    data.ctrl[:] = data.qpos[7:19]


def measure(path, hfield, steps, dt=0.005):
    model = mujoco.MjModel.from_xml_path(path)
    model.opt.timestep = dt
    if hfield:
        rng = np.random.default_rng(0)
        n = model.hfield_nrow[0] * model.hfield_ncol[0]
        # hfield data is normalised to [0, 1] and scaled by size[2] = 0.1 m.
        model.hfield_data[:n] = rng.uniform(0.0, 1.0, n)
    data = mujoco.MjData(model)
    times = []
    for _ in range(3):
        standing(model, data, 0.05 if hfield else 0.0)
        for _ in range(200):
            mujoco.mj_step(model, data)
        t = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        times.append((time.perf_counter() - t) / steps)
    return statistics.median(times) * 1e6


def main():
    model_dir = sys.argv[1]
    steps = 2000 if "--quick" in sys.argv else 20000
    for ground, name, hfield in [("plane", "scene_nomesh.xml", False), ("hfield", "scene_hfield_nomesh.xml", True)]:
        us = measure(os.path.join(model_dir, name), hfield, steps)
        print(json.dumps({"bench": "mujoco_anymal_c", "ground": ground, "dt": 0.005, "threads": 1,
                          "mujoco": mujoco.__version__, "us_per_step": round(us, 2)},
                         separators=(",", ":")))  # compact, as the Rust side prints and parses


if __name__ == "__main__":
    main()

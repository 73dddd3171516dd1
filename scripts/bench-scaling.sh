#!/usr/bin/env bash
# End-to-end scaling benchmark of `wbc train --local` (issue 5): for each (mode, actors) case,
# a fresh short run of the full task, then the per-iteration TensorBoard scalars averaged over
# the iterations after warm-up. Prints one JSON object per case and a summary, e.g.
#   {"mode": "async", "actors": 2, "envs_per_actor": 64, "samples_per_s": ..., "learner_wait": ...,
#    "actor_busy": ..., "iterations": ...}
# Usage: scripts/bench-scaling.sh [iterations=30] [cases="sync:1 sync:2 async:1 async:2"]
# Needs a release build (scripts/run.sh makes one). Results go to runs/bench-scaling/.
set -euo pipefail
cd "$(dirname "$0")/.."
ITER=${1:-30}
CASES=${2:-"sync:1 sync:2 async:1 async:2"}
ENVS=${WBC_BENCH_ENVS:-64}
CONFIG=${WBC_BENCH_CONFIG:-configs/train.toml}
WARMUP=${WBC_BENCH_WARMUP:-5}
OUT=runs/bench-scaling
mkdir -p "$OUT"
for case in $CASES; do
  mode=${case%%:*}; actors=${case##*:}
  dir="$OUT/${mode}-${actors}"
  rm -rf "$dir"
  ./target/release/wbc train --local --config "$CONFIG" --iterations "$ITER" --run-dir "$dir" \
    --mode "$mode" --actors "$actors" --envs "$ENVS" >"$dir.log" 2>&1 || {
      echo "bench-scaling: case $case failed, see $dir.log" >&2; exit 1; }
  .venv/bin/python - "$dir" "$mode" "$actors" "$ENVS" "$WARMUP" <<'PY'
import json, sys, glob
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
d, mode, actors, envs, warmup = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
acc = EventAccumulator(d + "/tb", size_guidance={"scalars": 0}); acc.Reload()
def mean(tag):
    v = [e.value for e in acc.Scalars(tag)][warmup:] if tag in acc.Tags()["scalars"] else []
    return sum(v) / len(v) if v else None
it = len(acc.Scalars("perf/samples_per_s"))
print(json.dumps({"mode": mode, "actors": actors, "envs_per_actor": envs,
    "samples_per_s": mean("perf/samples_per_s"), "learner_wait": mean("perf/learner_wait"),
    "actor_busy": mean("perf/actor_busy"), "update_s": mean("perf/update_s"),
    "wait_s": mean("perf/wait_s"), "iterations_scored": max(it - warmup, 0)}))
PY
done

#!/usr/bin/env bash
# The main job on a fresh machine: install what is missing, build, and run a short local
# training of the pose-tracking controller on the embedded default configuration (learner + 2
# actor processes on loopback). Extra arguments go to `wbc train`, e.g. --iterations 200.
# Results: runs/default/ (checkpoints, TensorBoard logs in tb/, the exported policy in export/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release -p learner --bin wbc -p actor --bin wbc-actor
exec ./target/release/wbc train --local --iterations "${WBC_ITERATIONS:-20}" "$@"

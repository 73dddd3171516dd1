#!/usr/bin/env bash
# The main job on a fresh machine: install what is missing, build, run.
# Today that is the physics demo (the robot dropped on flat ground at its default stance)
# and, when the learner crate is present, a short PPO training on a pendulum swing-up.
# The pose-tracking training (`train --local`) replaces this once the task and the
# distributed layer land (docs/ARCHITECTURE.md, "Status").
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --workspace --examples --bins
cargo run --release -p sim-core --example stand -- assets/robots/alma/robot.toml 3
if [ -f learner/Cargo.toml ] && ls learner/examples/*.rs >/dev/null 2>&1; then
  ex=$(basename "$(ls learner/examples/*.rs | head -n 1)" .rs)
  cargo run --release -p learner --example "$ex"
fi

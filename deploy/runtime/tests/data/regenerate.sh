#!/usr/bin/env bash
# Rebuilds the committed test bundles under deploy/runtime/tests/data/ from fresh learner runs,
# and their torch-computed expected outputs. Needs target/debug/wbc (built if missing) and the
# project .venv (scripts/setup.sh).
#
#   smoke/  configs/smoke.toml as is: elu, [64, 64], no observation normaliser
#   norm/   the same with the actor observation normaliser on and tanh (exercises obs_norm.*)
#
# Each gets manifest.json + policy.safetensors (what wbc-deploy reads) and expected.json.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../../.." && pwd)
cd "$root"
py=.venv/bin/python
[ -x "$py" ] || { echo "$py missing: run scripts/setup.sh" >&2; exit 1; }
[ -x target/debug/wbc ] || cargo build -p learner --bin wbc -p actor
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

cp configs/smoke.toml "$tmp/smoke.toml"
sed '/^critic_hidden_dims/a actor_obs_normalization = true\nactivation = "tanh"' \
  configs/smoke.toml > "$tmp/norm.toml"
grep -q '^actor_obs_normalization = true' "$tmp/norm.toml"

for name in smoke norm; do
  ./target/debug/wbc train --local --config "$tmp/$name.toml" --run-dir "$tmp/run-$name" \
    > "$tmp/$name.log" 2>&1 || { cat "$tmp/$name.log" >&2; exit 1; }
  mkdir -p "$here/$name"
  cp "$tmp/run-$name/export/manifest.json" "$tmp/run-$name/export/policy.safetensors" "$here/$name/"
  "$py" "$here/expected.py" "$tmp/run-$name/export" "$here/$name/expected.json" 16 0
done

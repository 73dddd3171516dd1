#!/usr/bin/env bash
# Installs what a fresh machine lacks for building and testing this project:
#   - a project-local virtualenv (.venv) with the PyPI torch wheel whose libtorch tch links against,
#     plus the Python packages the tests and benchmarks compare against;
#   - .libtorch -> the wheel's torch/ folder (read by .cargo/config.toml).
# Idempotent: re-running it only checks what is already there.
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH_VERSION=2.15.0
PY=${PYTHON:-python3}
# Python packages: torch for libtorch; the rest are test/benchmark peers.
PY_PKGS=("torch==${TORCH_VERSION}" "numpy" "safetensors" "onnx" "onnxruntime" "tensorboard")

if ! command -v cargo >/dev/null; then
  echo "setup: cargo not found; install a Rust toolchain (rustup) first" >&2
  exit 1
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi

if ! .venv/bin/python -c "import torch, sys; sys.exit(0 if torch.__version__.split('+')[0] == '${TORCH_VERSION}' else 1)" 2>/dev/null; then
  echo "setup: installing torch==${TORCH_VERSION} into .venv (about 5 GB, a few minutes)"
  .venv/bin/pip install --quiet --disable-pip-version-check "torch==${TORCH_VERSION}"
fi

missing=()
for spec in "${PY_PKGS[@]:1}"; do
  mod=${spec%%=*}
  .venv/bin/python -c "import ${mod}" 2>/dev/null || missing+=("$spec")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]} into .venv"
  .venv/bin/pip install --quiet --disable-pip-version-check "${missing[@]}"
fi

# Plots use DejaVu Sans for their text (without it they are drawn without labels).
if [ ! -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] && command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
  echo "setup: installing fonts-dejavu-core (plot labels)"
  (apt-get update -qq && apt-get install -y -qq fonts-dejavu-core) >/dev/null 2>&1 || echo "setup: could not install fonts-dejavu-core; plots will have no text"
fi

torch_dir=$(.venv/bin/python -c "import torch, os; print(os.path.dirname(torch.__file__))")
ln -sfn "$torch_dir" .libtorch
echo "setup: libtorch at .libtorch -> $torch_dir"

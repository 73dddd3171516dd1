#!/usr/bin/env bash
# The whole test suite: installs what is missing (scripts/setup.sh), then every crate's tests.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace "$@"

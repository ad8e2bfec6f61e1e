#!/usr/bin/env bash
# The main job: the paper's Table I comparison on the simulated mannequin, with its report.
# Extra arguments go to `hairloop run` (e.g. --set experiment.trials=3).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/setup.sh
cargo build --release --locked -p hairloop
exec target/release/hairloop run experiments/paper-table1.toml "$@"

#!/usr/bin/env bash
# The main job: the paper's Table I comparison on the simulated mannequin, with its report.
# Extra arguments go to `hairloop run` (e.g. --set experiment.trials=3).
set -euo pipefail
cd "$(dirname "$0")/.."
# the main job builds no OpenCV stage: hairloop without its feature `opencv` (the OpenCV stages'
# library, hairloop-calibrate, the emulator), and no OpenCV to install
HAIRLOOP_SETUP_OPENCV=0 . scripts/setup.sh
cargo build --release --locked -p hairloop --no-default-features
exec target/release/hairloop run experiments/paper-table1.toml "$@"

#!/usr/bin/env bash
# The real robot path closed without hardware (experiments/robot-emulated.toml): builds the
# release binaries, starts mycobot-sim-emulator (the myCobot protocol on a pty, the simulated
# mannequin in front of the camera) with its socket and pty link in reports/robot-emulated/,
# runs the experiment (each trial's target rendered by the emulator), and stops the emulator.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release -p hairloop --bins
dir=reports/robot-emulated
mkdir -p "$dir"
bin=target/release/mycobot-sim-emulator
"$bin" serve --socket "$dir/sim.sock" --link "$dir/tty" --experiment experiments/robot-emulated.toml \
    --time-scale "${HAIRLOOP_EMULATOR_TIME_SCALE:-10}" > "$dir/emulator.out" &
emulator=$!
trap 'kill $emulator 2>/dev/null || true' EXIT
for _ in $(seq 50); do [ -S "$dir/sim.sock" ] && break; sleep 0.1; done
target/release/hairloop run experiments/robot-emulated.toml "$@"

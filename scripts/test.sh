#!/usr/bin/env bash
# The test suite: formatting, lints, and every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
HAIRLOOP_SETUP_TESTS=1 . scripts/setup.sh
cargo fmt --all -- --check
# Clippy's lints run inside the test build: clippy-driver compiles the workspace's own crates, as
# `cargo clippy` runs it (these two variables are how cargo-clippy hands it over), so the
# workspace is compiled once instead of checked and then built. Warnings are errors.
clippy_driver=$(command -v clippy-driver) || { echo "error: clippy-driver not found (rustup component add clippy)" >&2; exit 1; }
export RUSTC_WORKSPACE_WRAPPER="$clippy_driver"
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
# --timings: target/cargo-timings/ shows what the build spends its time on
cargo test --workspace --all-targets --locked --no-run --timings
# every test, of the units just built: a plain `cargo test` would build the examples again, as
# programs (the build above made them test harnesses), and mixes doc tests with no other target
cargo test --workspace --locked --lib --bins --tests --examples
cargo test --workspace --locked --doc
# The main command builds the runner without its feature `opencv` (scripts/main.sh), which no
# test build does: compile that library too (after the tests, so that the binaries they ran
# stay the full build's)
cargo build -p hairloop --no-default-features --lib --locked

#!/usr/bin/env bash
# Installs what hairloop needs on a Debian machine, only what is missing. Sourced by
# scripts/main.sh and scripts/test.sh, so each of the README's two commands stands alone.
set -euo pipefail

packages=(pkg-config clang libclang-dev libopencv-dev opencv-data fonts-dejavu-core)
# the tests start a real one-node Slurm (munged, slurmctld, slurmd) for the sweep's job arrays
# (and python3: a test runs scripts/capture-realsense.py's camera-free path)
[ "${HAIRLOOP_SETUP_TESTS:-}" = 1 ] && packages+=(slurm-wlm munge python3)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing Debian packages: ${missing[*]}" >&2
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

if ! command -v cargo >/dev/null 2>&1; then
  [ -f "$HOME/.cargo/env" ] && . "$HOME/.cargo/env"
fi
command -v cargo >/dev/null 2>&1 || { echo "error: cargo not found; install a Rust toolchain (rustup) first" >&2; exit 1; }

#!/usr/bin/env bash
# Installs what hairloop needs on a Debian machine, only what is missing. Sourced by
# scripts/main.sh and scripts/test.sh, so each of the README's two commands stands alone.
set -euo pipefail

# libc6-dev: the C library's headers and start files, which linking needs (clang used to bring
# it; gcc only recommends it)
packages=(fonts-dejavu-core libc6-dev)
# OpenCV and what its crate generates the bindings with (libclang), for what links OpenCV (the
# runner's feature `opencv`); scripts/main.sh builds without it and sets HAIRLOOP_SETUP_OPENCV=0
[ "${HAIRLOOP_SETUP_OPENCV:-1}" = 1 ] && packages+=(pkg-config clang libclang-dev libopencv-dev opencv-data)
# a C compiler for the C libraries every build compiles (zstd, lz4), if there is none
command -v cc >/dev/null 2>&1 || packages+=(gcc)
# the tests start a real one-node Slurm (munged, slurmctld, slurmd) for the sweep's job arrays
# (and python3: a test runs scripts/capture-realsense.py's camera-free path; python3-venv: the
# ONNX Runtime wheel below)
[ "${HAIRLOOP_SETUP_TESTS:-}" = 1 ] && packages+=(slurm-wlm munge python3 python3-venv)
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

# ONNX Runtime's CPU library, for the tests of the `onnx` extractor's engine "onnxruntime": the
# PyPI wheel (the library alone: --no-deps) in a virtual environment under target/, named by
# ORT_DYLIB_PATH as that engine reads it
if [ "${HAIRLOOP_SETUP_TESTS:-}" = 1 ]; then
  ort_venv=target/onnxruntime
  ort_library() { ls "$ort_venv"/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* 2>/dev/null | head -1; }
  if [ -z "$(ort_library)" ]; then
    echo "installing ONNX Runtime 1.32.0 from PyPI into $ort_venv" >&2
    python3 -m venv "$ort_venv"
    "$ort_venv/bin/pip" install --quiet --no-deps onnxruntime==1.32.0 >&2
  fi
  ORT_DYLIB_PATH="$PWD/$(ort_library)"
  export ORT_DYLIB_PATH
fi

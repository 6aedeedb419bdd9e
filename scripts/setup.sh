#!/usr/bin/env bash
# Installs what talkbench needs from Debian 12's packages (only what is
# missing) and builds it into build/: everything, or only the targets given
# (scripts/run.sh builds the talkbench binary and its plugins, scripts/test.sh
# everything). Idempotent: a second run installs nothing and rebuilds only
# what changed. Needs root (or sudo) only when a package is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  # toolchain
  cmake ninja-build g++ ccache lld pkg-config git
  # libraries of the layers (DESIGN.md section 1)
  libeigen3-dev libfmt-dev nlohmann-json3-dev libopenmesh-dev
  libsndfile1-dev libsamplerate0-dev flite1-dev libflite1 libxxhash-dev
  libvtk9-dev libtorch-dev libgloo-dev libopenblas0-pthread zlib1g-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  # the forced aligner (speech/aligner.cpp) and its benchmark (bench/align_accuracy.py)
  pocketsphinx pocketsphinx-en-us libpocketsphinx-dev libsphinxbase-dev espeak-ng
  # the real-engine check of the scale-out (scripts/slurm_check.sh)
  slurm-wlm munge bc
  # headless rendering, the report check, fixtures, fuzzing
  xvfb xauth chromium python3 python3-numpy clang-14 libclang-rt-14-dev
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get -o DPkg::Lock::Timeout=600 update -qq
  $SUDO apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

build_dir=${TB_BUILD_DIR:-build}
if [ ! -f "$build_dir/build.ninja" ]; then
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >&2
fi
jobs=${TB_JOBS:-$(nproc)}
# setup.sh [TARGET...]: only these targets (the main command builds talkbench
# and the plugins it opens); none: everything, tests and benchmarks included.
if [ $# -gt 0 ]; then
  cmake --build "$build_dir" -j "$jobs" --target "$@" >&2
else
  cmake --build "$build_dir" -j "$jobs" >&2
fi

#!/usr/bin/env bash
# How long a newcomer waits: (1) a clean build of everything (tests and
# benchmarks included) without ccache, (2) scripts/run.sh on a fresh clone,
# packages installed, until talkbench prints its first line. Both in a
# temporary folder, with ccache disabled (CCACHE_DISABLE=1), so neither reads
# a cache that earlier builds filled. Targets: (1) at most 10 min, (2) at most
# 4 min on the project's 2-core machine. Run it on an idle machine.
#   bench/build_time.sh [clean|run|both] [WORK]     (default: both, /tmp/tb-build-time)
# Prints one line per measure; (1) also the slowest compile steps from ninja's log.
set -euo pipefail
what=${1:-both}
work=${2:-/tmp/tb-build-time}
repo=$(cd "$(dirname "$0")/.." && pwd)
jobs=${TB_JOBS:-$(nproc)}
export CCACHE_DISABLE=1
case "$what" in clean|run|both) ;; *) echo "usage: bench/build_time.sh [clean|run|both] [WORK]" >&2; exit 2 ;; esac
rm -rf "$work"
mkdir -p "$work"

now() { date +%s.%N; }
minutes() { awk -v s="$1" 'BEGIN { printf "%d min %04.1f s", int(s / 60), s - 60 * int(s / 60) }'; }

if [ "$what" != run ]; then
  b="$work/clean"
  t0=$(now)
  cmake -S "$repo" -B "$b" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$work/clean_configure.log" 2>&1
  t1=$(now)
  ninja -C "$b" -j "$jobs" > "$work/clean_build.log" 2>&1 || { tail -20 "$work/clean_build.log" >&2; exit 1; }
  t2=$(now)
  echo "clean build, no ccache, -j$jobs: $(minutes "$(echo "$t2 - $t0" | bc)") (configure $(minutes "$(echo "$t1 - $t0" | bc)"), $(grep -c '^\[' "$work/clean_build.log") steps)"
  # ninja's log: start and end in ms of each step; the slowest ten.
  echo "slowest steps (s, output):"
  awk -F'\t' 'NR > 1 { printf "%8.1f  %s\n", ($2 - $1) / 1000, $4 }' "$b/.ninja_log" | sort -rn | head -10
fi

if [ "$what" != clean ]; then
  c="$work/clone"
  t0=$(now)
  git clone --quiet --no-hardlinks "$repo" "$c"
  # Every line of run.sh's output with the seconds since the clone began; the
  # first that is not cmake's, ninja's, setup's or the compiler's is talkbench's
  # first output.
  first=$(cd "$c" && { scripts/run.sh demo --out out/demo 2>&1 || true; } | while IFS= read -r line; do
    case "$line" in
      "-- "* | CMake* | "["* | ninja:* | setup:* | "" | " "* | /* | "In file included"* | *": note: "* | *": warning: "*) continue ;;
    esac
    printf '%s\t%s\n' "$(echo "$(now) - $t0" | bc)" "$line"
    break
  done)
  # The demo goes on once the first line is read; stop it.
  pkill -f "$c/build/runners/talkbench" 2> /dev/null || true
  [ -n "$first" ] || { echo "run.sh printed nothing of talkbench's" >&2; exit 1; }
  echo "scripts/run.sh on a fresh clone, no ccache, to its first output: $(minutes "${first%%$'\t'*}") (\"${first#*$'\t'}\")"
fi

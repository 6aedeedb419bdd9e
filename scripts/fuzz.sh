#!/usr/bin/env bash
# Builds one libFuzzer target with clang-14 (address + undefined sanitizers) and
# runs it for a while, seeded with the real files of ../shared/assets and the
# fixtures of tests/fixtures that its reader takes.
#
#   scripts/fuzz.sh TARGET [SECONDS] [extra libFuzzer flags...]
#   scripts/fuzz.sh npy 60
#
# TARGET: npy pickle mesh textgrid wav wav_info vl index_list text safetensors torch_bin (the fuzz_<TARGET> targets
# of fuzz/CMakeLists.txt). Prints the executions, the rate and the findings;
# crashing inputs are kept in build-fuzz/findings/TARGET/. Exits 1 on a finding.
set -euo pipefail
cd "$(dirname "$0")/.."

target="${1:?usage: scripts/fuzz.sh TARGET [SECONDS] [libFuzzer flags...]}"
seconds="${2:-60}"
shift $(( $# >= 2 ? 2 : 1 ))
build="${TB_FUZZ_BUILD_DIR:-build-fuzz}"
assets="${TB_SHARED_ASSETS:-../shared/assets}"

case "$target" in
  npy) patterns=("*.npy") ;;
  pickle) patterns=("*.pkl" "*.pickle") ;;
  mesh) patterns=("*.ply" "*.obj") ;;
  textgrid) patterns=("*.TextGrid" "*.textgrid") ;;
  wav) patterns=("*.wav" "*.flac") ;;
  wav_info) patterns=("*.wav") ;;
  vl) patterns=("*.vl") ;;
  index_list) patterns=("*.txt") ;;
  text) patterns=("*.txt" "*.lab" "*.tsv") ;;
  safetensors) patterns=("*.safetensors") ;;
  torch_bin) patterns=("*.bin") ;;
  *) echo "fuzz.sh: unknown target '$target' (npy pickle mesh textgrid wav wav_info vl index_list text safetensors torch_bin)" >&2; exit 2 ;;
esac

if [[ ! -f "$build/build.ninja" ]]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -G Ninja -DTB_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
fi
ninja -C "$build" -j "${TB_JOBS:-2}" "fuzz_$target" >/dev/null

seeds="$build/seeds/$target"
corpus="$build/corpus/$target"
findings="$build/findings/$target"
mkdir -p "$seeds" "$corpus" "$findings"
n_seeds=0
for dir in "$assets" tests/fixtures; do
  [[ -d "$dir" ]] || continue
  for pattern in "${patterns[@]}"; do
    while IFS= read -r -d '' file; do
      cp -f "$file" "$seeds/$(echo "$file" | tr '/' '_')"
      n_seeds=$((n_seeds + 1))
    done < <(find -L "$dir" -type f -name "$pattern" -print0)
  done
done
echo "fuzz_$target: $n_seeds seed files, ${seconds} s"

before=$(find "$findings" -type f | wc -l)
log="$build/fuzz_$target.log"
set +e
"$build/fuzz/fuzz_$target" "$corpus" "$seeds" -max_total_time="$seconds" -print_final_stats=1 \
  -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=512 -artifact_prefix="$findings/" "$@" >"$log" 2>&1
rc=$?
set -e
after=$(find "$findings" -type f | wc -l)
execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
rate=$(grep -o 'exec/s: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
cov=$(grep -o 'cov: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
echo "fuzz_$target: executions ${execs:-?}, ${rate:-?} exec/s, coverage ${cov:-?}, corpus $(find "$corpus" -type f | wc -l) files"
echo "fuzz_$target: findings $((after - before)) new (${after} in $findings), exit $rc; log $log"
if [[ $rc -ne 0 ]]; then
  grep -E 'ERROR|SUMMARY|Test unit written|#0 |#1 |#2 |#3 ' "$log" | head -20
  exit 1
fi

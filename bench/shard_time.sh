#!/usr/bin/env bash
# Times sharded scoring against one machine on a VOCAset-size split (40
# sequences x 5023 vertices, 4 methods, every metric; the inputs of
# bench/score_time.sh: `talkbench demo` with 4 subjects x 10 sentences):
#   one       talkbench score --threads 2, into a fresh folder
#   2 shards  score --shard 1/2 and 2/2 at the same time (--threads 1 each), then merge
#   4 shards  the four shards two at a time (--threads 1 each), then merge
#   merge     the merge of the 4 shards alone
# prints the medians of RUNS runs of each, their ratios to `one`, and checks
# that every merged run's metrics.csv and tables equal the one-machine run's.
# On one machine, shards cannot be faster than its threads; the figures say
# what cutting a run costs (each shard opens the inputs again) and what the
# merge adds. Not part of ctest (a timing is not a test).
#
#   bench/shard_time.sh [BUILD_DIR] [RUNS]      (defaults: build, 3)
set -euo pipefail
build=${1:-build}
runs=${2:-3}
bin=$(realpath "$build/runners/talkbench")
[[ -x "$bin" ]] || { echo "shard_time: no talkbench under $build" >&2; exit 1; }
work=$(mktemp -d "${TMPDIR:-/tmp}/shard_time.XXXXXX")
trap 'rm -rf "$work"' EXIT
export TB_PROGRESS=off
"$bin" demo --subjects 4 --sentences 10 --model-steps 0 --out "$work/demo" > /dev/null 2>&1
args=(--dataset "vocaset:$work/demo/corpus" --split all)
for m in sim-lag2 sim-smooth sim-damped sim-style; do args+=(--pred "faceformer:$work/demo/predictions/$m=$m"); done

now() { date +%s.%N; }
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
same() {
  local f
  for f in metrics.csv tables.md tables.csv; do cmp -s "$work/one/$f" "$1/$f" || { echo "shard_time: $1/$f differs" >&2; exit 1; }; done
}
# shards N PARALLEL: N shards, PARALLEL at a time, then the merge; prints "total merge".
shards() {
  local n=$1 p=$2 dir=$work/s$1 i t0 t1
  rm -rf "$dir"
  t0=$(now)
  for ((i = 1; i <= n; ++i)); do
    "$bin" score "${args[@]}" --threads 1 --shard "$i/$n" --out "$dir/shards/$i" > /dev/null 2>&1 &
    if (( i % p == 0 )); then wait; fi
  done
  wait
  t1=$(now)
  "$bin" merge "$dir" --out "$dir" > /dev/null 2>&1
  same "$dir"
  echo "$(echo "$(now) - $t0" | bc -l) $(echo "$(now) - $t1" | bc -l)"
}

one=() two=() four=() merge=()
for ((r = 1; r <= runs; ++r)); do
  rm -rf "$work/one"
  t0=$(now)
  "$bin" score "${args[@]}" --threads 2 --out "$work/one" > /dev/null 2>&1
  one+=("$(echo "$(now) - $t0" | bc -l)")
  read -r t _ <<< "$(shards 2 2)"; two+=("$t")
  read -r t m <<< "$(shards 4 2)"; four+=("$t"); merge+=("$m")
done
o=$(median "${one[@]}")
printf 'shard_time: 40 sequences x 4 methods, medians of %d runs (%s)\n' "$runs" "$(nproc) CPUs"
printf '  one machine, 2 threads        %6.2f s\n' "$o"
for row in "2 shards at once, + merge:two" "4 shards 2 at a time, + merge:four" "the merge of 4 shards alone:merge"; do
  label=${row%%:*}; name=${row##*:}
  declare -n arr=$name
  t=$(median "${arr[@]}")
  printf '  %-30s%6.2f s   %5.2fx one machine\n' "$label" "$t" "$(echo "$t / $o" | bc -l)"
done
echo "  every merged run's metrics.csv and tables equal the one-machine run's"

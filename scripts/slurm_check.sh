#!/usr/bin/env bash
# Proof on a real engine (docs/scale_out.md): starts a single-node Slurm on
# this machine (scripts/slurm_local.sh), submits through it
#   1. a sharded `score` (4 array tasks, then the merge that waits on them),
#      and compares the merged run with the same score on one machine;
#   2. the same with array task 2 killed: the merge names its missing
#      sequences, `submit.sh 2` resubmits only that task and the run completes;
#   3. an `ablate quick` sweep (Stage I, the variants' array, the report) and
#      compares its tables with a one-machine `ablate quick`;
#   4. a 2-rank data-parallel `train` under srun (c10d Gloo; that 2 ranks give
#      one process's weights is tests/model's Training.TwoRanks... test);
# then stops the daemons it started, however it ends.
#   scripts/slurm_check.sh [WORK_DIR]     (default: a new folder under /tmp,
#                                          removed when every check holds)
#   TB_CHECKS="score ablate train" selects the checks (default: all three).
# Needs root, Debian's slurm-wlm and munge (scripts/setup.sh installs them) and
# a built talkbench (build/runners/talkbench, or TB_BIN). Prints one line per
# check with its time; exit 0 only when every check holds.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
tb=$(realpath "${TB_BIN:-build/runners/talkbench}")
[ -x "$tb" ] || { echo "slurm_check: no talkbench at $tb (scripts/setup.sh builds it)" >&2; exit 1; }
keep=${1:+yes}
work=$(realpath -m "${1:-$(mktemp -d /tmp/tb_slurm_check.XXXXXX)}")
mkdir -p "$work"
state=/tmp/tbsl.$$  # short: munge's socket path has a length limit
t_all=$(date +%s.%N)

failures=0
# At exit, however the script ends: the daemons stopped, their folder removed,
# and the work folder too when it was ours and every check held.
cleanup() {
  "$root/scripts/slurm_local.sh" stop "$state" > /dev/null 2>&1 || echo "slurm_check: stopping $state failed" >&2
  rm -rf "$state"
  if [ -z "$keep" ] && [ "$failures" -eq 0 ]; then rm -rf "$work"; fi
}
trap cleanup EXIT
"$root/scripts/slurm_local.sh" start "$state" > "$work/slurm_start.log"
# shellcheck disable=SC1091
. "$state/env"
export TB_TALKBENCH=$tb TB_PROGRESS=off

checks=${TB_CHECKS:-score ablate train}
want() { [[ " $checks " == *" $1 "* ]]; }
t0=0
begin() { t0=$(date +%s.%N); printf '%-72s' "$1"; }
ok() { printf 'ok   %6.1f s\n' "$(echo "$(date +%s.%N) - $t0" | bc)"; }
fail() { printf 'FAIL %6.1f s: %s\n' "$(echo "$(date +%s.%N) - $t0" | bc)" "$1"; failures=$((failures + 1)); }
# job_ids OUTPUT: the ids in submit.sh's "name: job ID" lines.
job_ids() { awk '$2 == "job" {print $3}' <<< "$1"; }
wait_jobs() { "$root/scripts/slurm_local.sh" wait "$state" "$@" --timeout 600; }
# same_run A B: the files a one-machine run and a merged run must write alike.
same_run() {
  local f
  for f in metrics.csv tables.md tables.csv tables.tex maps/meta.json maps/gt_variation.npy maps/template.ply; do
    cmp -s "$1/$f" "$2/$f" || { echo "$f differs"; return 1; }
  done
  for f in "$1"/maps/*.npy; do
    cmp -s "$f" "$2/maps/$(basename "$f")" || { echo "maps/$(basename "$f") differs"; return 1; }
  done
}

echo "slurm_check: Slurm $(sinfo --version | awk '{print $2}') on $(hostname -s), $(nproc) CPUs; work in $work"

# The corpus and two methods' predictions: the demo's synthetic corpus and simulations.
"$tb" demo --out "$work/demo" --model-steps 0 > "$work/demo.log" 2>&1
score_args=(--dataset "vocaset:$work/demo/corpus" --pred "faceformer:$work/demo/predictions/sim-lag2=lag"
            --pred "faceformer:$work/demo/predictions/sim-smooth=smooth" --bootstrap 1000)

if want score; then
begin "score on one machine"
"$tb" score "${score_args[@]}" --out "$work/single" > "$work/single.log" 2>&1 && ok || fail "see $work/single.log"

begin "score as 4 Slurm array tasks + merge (afterok): equal to one machine"
"$tb" score "${score_args[@]}" --emit-slurm 4 "$work/sharded" > "$work/sharded_emit.log"
out=$("$work/sharded/slurm/submit.sh")
# shellcheck disable=SC2046
if ! states=$(wait_jobs $(job_ids "$out")); then
  fail "jobs did not complete: $(tr '\n' ';' <<< "$states")"
elif ! why=$(same_run "$work/single" "$work/sharded"); then
  fail "$why"
else
  ok
fi

begin "array task 2 killed: merge names its sequences; submit.sh 2 completes"
"$tb" score "${score_args[@]}" --emit-slurm 4 "$work/failed" > "$work/failed_emit.log"
cd "$work/failed/slurm"
a=$(sbatch --parsable --array=1,3,4 score.sbatch)
b=$(sbatch --parsable --array=2 --export=ALL,TB_SCORE_KILL_AFTER=1 score.sbatch)
m=$(sbatch --parsable --dependency="afterany:$a:$b" merge.sbatch)
cd "$root"
wait_jobs "$a" > /dev/null || true
wait_jobs "$b" "$m" > "$work/failed_states.txt" || true
merge_log=$work/failed/slurm/logs/merge-$m.out
if ! grep -q "^${b}_2 FAILED" "$work/failed_states.txt"; then
  fail "task 2 did not fail: $(tr '\n' ';' < "$work/failed_states.txt")"
elif ! grep -q "shard 2/4 ($work/failed/shards/2), which did not finish" "$merge_log"; then
  fail "the merge did not name shard 2: $(tail -1 "$merge_log")"
elif [ -e "$work/failed/summary.json" ]; then
  fail "the merge wrote summary.json with a shard missing"
else
  out=$("$work/failed/slurm/submit.sh" 2)
  # shellcheck disable=SC2046
  if ! states=$(wait_jobs $(job_ids "$out")); then
    fail "the resubmitted jobs did not complete: $(tr '\n' ';' <<< "$states")"
  elif ! why=$(same_run "$work/single" "$work/failed"); then
    fail "$why"
  else
    ok
  fi
fi
echo "  merge's line for the killed shard: $(grep -o 'merge: the shards do not cover.*' "$merge_log" | cut -c1-160)..."
fi

if want ablate; then
begin "ablate quick on one machine"
"$tb" ablate quick --out "$work/ablate_single" --no-render > "$work/ablate_single.log" 2>&1 && ok ||
  fail "see $work/ablate_single.log"

begin "ablate quick as a Slurm sweep (stage1, variants array, report): same"
"$tb" ablate quick --emit-slurm "$work/ablate_sweep" --no-render > "$work/ablate_emit.log" 2>&1
out=$("$work/ablate_sweep/slurm/submit.sh")
# shellcheck disable=SC2046
if ! states=$(wait_jobs $(job_ids "$out")); then
  fail "jobs did not complete: $(tr '\n' ';' <<< "$states")"
elif ! diff -q <(grep -vE '^- [a-z0-9_]+_s: ' "$work/ablate_single/tables.md") \
               <(grep -vE '^- [a-z0-9_]+_s: ' "$work/ablate_sweep/tables.md") > /dev/null; then
  # (the tables' "Time" section holds each run's own timings)
  fail "tables.md differs: diff $work/ablate_single/tables.md $work/ablate_sweep/tables.md"
else
  ok
fi
fi

if want train; then
begin "train: 2 ranks under srun (c10d Gloo, Slurm's variables, a file store)"
"$tb" synth --layout vocaset --subjects 2 --sentences 3 --out "$work/train_corpus" > /dev/null 2>&1
train_args=(train --stage 2 --dataset "vocaset:$work/train_corpus" --split ratio:80-10-10 --steps 6 --batch-size 4
            --seed 3 --out "$work/train_two")
t=$(sbatch --parsable --ntasks=2 --cpus-per-task=1 --output="$work/train_two.log" \
      --wrap "srun $(printf '%q ' "$tb" "${train_args[@]}")")
if ! states=$(wait_jobs "$t"); then
  fail "the 2-rank job did not complete: $states (see $work/train_two.log)"
elif ! grep -q '"world_size": 2' "$work/train_two/train.json"; then
  fail "train.json does not say 2 ranks"
elif ! grep -q "rank 1 of 2: trained to step 6/6 (completed)" "$work/train_two.log"; then
  fail "rank 1 did not finish: $(tail -2 "$work/train_two.log" | tr '\n' ' ')"
else
  ok
  echo "  $(grep -o 'checkpoint.safetensors: trained to step.*final loss [0-9.]*' "$work/train_two.log")"
fi
fi

printf 'slurm_check: %d failure(s) in %.0f s (work in %s)\n' "$failures" "$(echo "$(date +%s.%N) - $t_all" | bc)" "$work"
[ "$failures" -eq 0 ]

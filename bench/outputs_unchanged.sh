#!/usr/bin/env bash
# Are the outputs of a refactoring unchanged? Runs the same scenarios with two
# talkbench binaries in the same folder (absolute paths enter the outputs),
# then compares every file the two wrote (bench/outputs_diff.py): equal but
# for provenance (git hash, times), or the differences named.
#   bench/outputs_unchanged.sh OLD/talkbench NEW/talkbench [WORK]
# Scenarios: synth (VOCAset, BIWI, ESD); score --pred still on VOCAset and
# BIWI; train Stage II and Stage I; score --pred model:; styles with two
# checkpoints; ablate quick; demo. About 2 min per binary on 2 cores.
set -euo pipefail
old=$(realpath "$1"); new=$(realpath "$2"); work=${3:-/tmp/tb-outputs-unchanged}
here=$(cd "$(dirname "$0")" && pwd)
scenarios() {
  local TB=$1 O=$2
  rm -rf "$O"; mkdir -p "$O"; cd "$O"
  "$TB" synth --layout vocaset --subjects 3 --sentences 4 --seed 3 --quiet --out voca > /dev/null
  "$TB" synth --layout biwi --subjects 2 --sentences 3 --seed 3 --quiet --out biwi > /dev/null
  "$TB" synth --layout esd --subjects 2 --sentences 3 --seed 3 --quiet --out esd > /dev/null
  "$TB" score --dataset vocaset:voca --split all --pred still --out score_still > log_score.txt 2>&1
  "$TB" score --dataset biwi:biwi --split all --pred still --out score_biwi >> log_score.txt 2>&1
  "$TB" train --dataset vocaset:voca --steps 4 --batch-size 2 --checkpoint-every 2 --out train > log_train.txt 2>&1
  "$TB" train --stage 1 --dataset esd:esd --steps 3 --batch-size 2 --out s1 >> log_train.txt 2>&1
  "$TB" score --dataset vocaset:voca --split ratio:80-10-10 --part val --pred model:train/checkpoint.safetensors=m \
    --pred still --out score_model >> log_score.txt 2>&1
  "$TB" styles --checkpoint s1/checkpoint.safetensors --checkpoint train/checkpoint.safetensors --dataset esd:esd \
    --part all --out styles > log_styles.txt 2>&1
  "$TB" ablate quick --no-render --out abl > log_ablate.txt 2>&1
  "$TB" demo --out demo > log_demo.txt 2>&1
  cd - > /dev/null
}
rm -rf "$work.old" "$work.new"
scenarios "$old" "$work"; mv "$work" "$work.old"
scenarios "$new" "$work"; mv "$work" "$work.new"
/usr/bin/python3 "$here/outputs_diff.py" "$work.old" "$work.new"

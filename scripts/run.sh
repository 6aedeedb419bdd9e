#!/usr/bin/env bash
# The main command of the README: set up, build, then run talkbench with the
# given arguments (default: the demo on the synthetic corpus, into out/demo).
set -euo pipefail
cd "$(dirname "$0")/.."
# Only what the main job needs: the binary (its plugins are its dependencies),
# not the tests and benchmarks (scripts/test.sh builds those).
scripts/setup.sh talkbench
if [ $# -eq 0 ]; then
  set -- demo --out out/demo
fi
exec "${TB_BUILD_DIR:-build}/runners/talkbench" "$@"

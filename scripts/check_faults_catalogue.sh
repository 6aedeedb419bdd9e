#!/usr/bin/env bash
# Checks docs/faults.md: every row of its tables names at least one test
# ("binary: Suite.Test"), and every test it names is defined in tests/.
# Run by ctest (docs.FaultsCatalogue); prints the rows that fail.
set -euo pipefail
cd "$(dirname "$0")/.."
doc=docs/faults.md
bad=0
rows=0
while IFS= read -r line; do
  case "$line" in
    "| fault |"*|"|---"*) continue ;;
    "| "*) ;;
    *) continue ;;
  esac
  rows=$((rows + 1))
  tests=$(printf '%s' "$line" | grep -oE '[A-Z][A-Za-z0-9]*\.[A-Z][A-Za-z0-9]*' || true)
  if [ -z "$tests" ]; then
    echo "no test named: $line"; bad=1; continue
  fi
  for t in $tests; do
    suite=${t%%.*}; name=${t#*.}
    grep -rqE "TEST(_F|_P)?\\($suite, *$name\\)" tests/ || { echo "no such test $t in: $line"; bad=1; }
  done
done < "$doc"
echo "faults catalogue: $rows rows"
[ "$rows" -ge 54 ] || { echo "fewer than 54 rows"; bad=1; }
exit $bad

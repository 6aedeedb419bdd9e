#!/usr/bin/env bash
# CI render check (called by .ci/run after the tests): BUILD_DIR is $1.
#   1. `talkbench render` without a display says so in one line and exits 1;
#   2. the demo's renders (talkbench demo --render) under xvfb-run -a;
#   3. the heatmaps: 800 x 800, 10-90 % non-background, both ends of the colour
#      map present, the top end on a mesh (render_check heatmaps);
#   4. the golden image: the fixed synthetic scene at 400 px against
#      tests/golden/heatmap_front_400.png (mean |diff| <= 2.0 of 255, at most
#      2 % of pixels off by more than 24);
#   5. report.html in headless Chromium: a screenshot showing text and heatmaps;
#   6. the same pipeline on the BIWI layout (talkbench demo --layout biwi
#      --render): its heatmaps pass check 3 on the 23370-vertex topology.
# Outputs stay in BUILD_DIR/ci_render for people to look at.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build}"
tb="$build/runners/talkbench"
check="$build/tests/render/render_check"
out="$build/ci_render"
for f in "$tb" "$check"; do
  [ -x "$f" ] || { echo "ci_render_check: $f is not built"; exit 1; }
done
command -v xvfb-run >/dev/null || { echo "ci_render_check: xvfb-run is missing (apt-get install xvfb)"; exit 1; }
rm -rf "$out"
mkdir -p "$out"
# -noreset: Xvfb would reset whenever its last client disconnects (tests/render/CMakeLists.txt).
xvfb() { xvfb-run -a -n 181 -s "-screen 0 1280x1024x24 -noreset" "$@"; }

# 1. No display: one line, exit 1, no abort.
"$check" synth "$out/nodisplay" 6 8
set +e
env -u DISPLAY "$tb" render "$out/nodisplay" 2> "$out/nodisplay.err"
code=$?
set -e
lines=$(wc -l < "$out/nodisplay.err")
if [ "$code" -ne 1 ] || [ "$lines" -ne 1 ] || ! grep -q "no X display" "$out/nodisplay.err"; then
  echo "ci_render_check: FAIL without a display: exit $code, $lines line(s):"; cat "$out/nodisplay.err"; exit 1
fi
echo "ok   without a display: exit 1, one line: $(cat "$out/nodisplay.err")"

# 2. The demo's renders.
run="$out/run"
xvfb "$tb" demo --out "$run" --render > "$out/demo.log" 2>&1 || { cat "$out/demo.log"; exit 1; }
tail -n 3 "$out/demo.log"

# 3. The heatmaps.
"$check" heatmaps "$run/renders" 800

# 4. The golden image.
xvfb "$check" golden "$out/golden_now.png" 400
"$check" compare "$out/golden_now.png" tests/golden/heatmap_front_400.png 2.0 0.02

# 5. report.html in headless Chromium.
[ -f "$run/report.html" ] || { echo "ci_render_check: $run/report.html is missing"; exit 1; }
grep -q 'renders/error_' "$run/report.html" || { echo "ci_render_check: report.html shows no renders"; exit 1; }
chrome=$(command -v chromium || command -v chromium-browser || true)
[ -n "$chrome" ] || { echo "ci_render_check: chromium is missing (apt-get install chromium)"; exit 1; }
profile=$(mktemp -d)
# The page is long (tables first, then the pictures): a tall window shows both.
timeout 120 "$chrome" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync --user-data-dir="$profile" \
  --hide-scrollbars --screenshot="$out/report.png" --window-size=1200,9000 "file://$(realpath "$run/report.html")" \
  > "$out/chromium.log" 2>&1 || { cat "$out/chromium.log"; rm -rf "$profile"; exit 1; }
rm -rf "$profile"
"$check" screenshot "$out/report.png"

# 6. The BIWI layout end to end: score, renders, report.
biwi="$out/biwi"
xvfb "$tb" demo --layout biwi --subjects 2 --sentences 2 --model-steps 0 --out "$biwi" --render > "$out/biwi.log" 2>&1 \
  || { cat "$out/biwi.log"; exit 1; }
grep -q '"layout": "biwi"' "$biwi/maps/meta.json" || { echo "ci_render_check: $biwi is not a biwi run"; exit 1; }
"$check" heatmaps "$biwi/renders" 800
grep -q 'renders/error_' "$biwi/report.html" || { echo "ci_render_check: the biwi report.html shows no renders"; exit 1; }
echo "ok   biwi layout: scored, rendered and reported ($(tail -n 3 "$out/biwi.log" | head -n 1))"
echo "ci_render_check: all checks passed (outputs in $out)"

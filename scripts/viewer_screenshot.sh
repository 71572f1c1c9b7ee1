#!/usr/bin/env bash
# The docs screenshot of `tactile view` (docs/images/viewer.png): a short episode of the real
# environment (random actions, python_worker/tests/test_viewer.py's make_run), written as .rrd by
# `python -m tactile view` and rendered by the Rerun viewer under Xvfb with software Vulkan (lavapipe).
#
#   scripts/viewer_screenshot.sh [OUT.png] [RUN_DIR]    (default: docs/images/viewer.png, a new demo run)
#
# Needs: the worker environment (.tactile/venv with rerun-sdk) and, on Debian/Ubuntu,
#   apt-get install xvfb mesa-vulkan-drivers libgl1-mesa-dri libegl1 libvulkan1 libxkbcommon-x11-0
# Takes about 10-30 s on a CPU (software rendering). Not part of the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=$(realpath -m "${1:-docs/images/viewer.png}")
venv=${TACTILE_VENV:-$root/.tactile/venv}
py=$venv/bin/python
rerun=$venv/bin/rerun
[ -x "$py" ] && [ -x "$rerun" ] || { echo "error: $venv has no python or rerun; run \`tactile setup\`" >&2; exit 2; }
command -v Xvfb >/dev/null || { echo "error: Xvfb is missing: apt-get install xvfb mesa-vulkan-drivers libgl1-mesa-dri libegl1 libvulkan1 libxkbcommon-x11-0" >&2; exit 2; }

# Rerun's usage analytics off for everything started here (see docs/viewer.md).
export CI=${CI:-1}
unset FORCE_RERUN_ANALYTICS

work=$(mktemp -d /tmp/tactile-shot.XXXXXX)
xvfb_pid=""
cleanup() {
  if [ -n "$xvfb_pid" ]; then kill "$xvfb_pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

run_dir=${2:-}
if [ -z "$run_dir" ]; then
  run_dir=$work/demo-run
  PYTHONPATH=$root/python_worker/tests nice "$py" -c "import sys; from test_viewer import make_run; make_run(sys.argv[1], steps=60, seed=1)" "$run_dir" >/dev/null
fi
nice "$py" -m tactile view "$run_dir" --save "$work/episode.rrd" --quiet

# A free display number.
display=99
while [ -e "/tmp/.X11-unix/X$display" ] || [ -e "/tmp/.X$display-lock" ]; do display=$((display + 1)); done
Xvfb ":$display" -screen 0 1600x900x24 -nolisten tcp >"$work/xvfb.log" 2>&1 &
xvfb_pid=$!
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X$display" ] && break; sleep 0.1; done

mkdir -p "$(dirname "$out")"
DISPLAY=":$display" nice timeout 180 "$rerun" --window-size 1400x800 --screenshot-to "$out" "$work/episode.rrd" >"$work/rerun.log" 2>&1 || {
  echo "error: the viewer did not write a screenshot; its log:" >&2
  tail -20 "$work/rerun.log" >&2
  exit 1
}
[ -s "$out" ] || { echo "error: $out is empty" >&2; exit 1; }
# The viewer renders at twice the window size; halve it for the docs (Pillow is in the venv).
"$py" -c "import sys; from PIL import Image; im = Image.open(sys.argv[1]); im.resize((im.width // 2, im.height // 2), Image.LANCZOS).save(sys.argv[1], optimize=True)" "$out" || true
echo "wrote $out"

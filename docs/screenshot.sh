#!/usr/bin/env bash
# Regenerates docs/rerun-view.png, the README's picture of the Rerun view: pattern c, 9 robots, seed 1, 1500 steps
# with a kill, a partition and a pause, recorded with --rerun save:, opened in the native viewer under a virtual X
# display (software Vulkan) and captured from the screen. Needs the Debian packages xvfb, mesa-vulkan-drivers,
# libvulkan1, imagemagick and xdotool (to move the pointer out of the way). The viewer runs with a HOME of its
# own, so that no layout saved by an earlier session replaces the recording's blueprint. Every process it starts
# is stopped by its pid.
#
#   docs/screenshot.sh [OUT.png]          (from the repository root; default docs/rerun-view.png)
set -euo pipefail
cd "$(dirname "$0")/.."
out_png="${1:-docs/rerun-view.png}"
python="${PYTHON:-.venv/bin/python}"
rerun_bin="${RERUN:-$(dirname "$python")/rerun}"
display="${SCREENSHOT_DISPLAY:-:98}"
size="1600x1000"
work="$(mktemp -d)"
export RERUN_ANALYTICS=0
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
    rm -rf "$work"
}
trap cleanup EXIT

"$python" -m deploy.cli run --scenario deploy/config/scenarios/c9.toml --steps 1500 --seed 1 --no-progress \
    --faults kill=3@900 --faults partition=1000-1500:5+6+9 --faults pause=7@1200-1500 \
    --out "$work/run" --rerun "save:$work/run.rrd" >/dev/null

Xvfb "$display" -screen 0 "${size}x24" -extension Composite -nolisten tcp >/dev/null 2>&1 &
pids+=($!)
sleep 2
mkdir -p "$work/home"
HOME="$work/home" XDG_DATA_HOME="$work/home/data" XDG_CONFIG_HOME="$work/home/config" \
    DISPLAY="$display" MESA_VK_WSI_DEBUG=sw WGPU_BACKEND=vulkan \
    "$rerun_bin" --window-size "$size" "$work/run.rrd" >"$work/viewer.log" 2>&1 &
pids+=($!)
sleep 3
DISPLAY="$display" xdotool mousemove 1599 999  # no hover tooltip in the picture
sleep "${SCREENSHOT_WAIT_S:-25}"  # software rendering: the window takes a while to open and draw
DISPLAY="$display" import -window root "$out_png"
echo "$out_png"

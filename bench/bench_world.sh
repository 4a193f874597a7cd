#!/usr/bin/env bash
# Renderer benchmark (issue #5): 640x480 stereo pairs of the default world on one thread, plain and
# with noise + motion blur, against OpenCV baselines measured in the same run (cv::remap and
# cv::warpPerspective of both images). Writes $DVSLAM_OUT_DIR/bench/world.json.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
BIN="$BUILD/bin/dvslam-world"
[[ -x "$BIN" ]] || { echo "bench_world: $BIN not built (./dvslam build)" >&2; exit 1; }
mkdir -p "$OUT"
"$BIN" bench --world "${DVSLAM_BENCH_WORLD:-office_loop}" --frames "${DVSLAM_BENCH_WORLD_FRAMES:-200}" \
  --json "$OUT/world.json" > /dev/null
echo "bench_world: wrote $OUT/world.json" >&2

#!/usr/bin/env bash
# Place recognition (common/place, ALGORITHMS.md §9): query time with 1,000 keyframes in the database
# (~400 descriptors each), vocabulary (k = 10, L = 5) load time, each with a baseline measured in the same
# run (brute-force BoW scoring against every keyframe; reading + verifying the file without building the
# tree; a full-size 100k-leaf tree is timed too). Descriptors: our 64-D U-SURF (common/vision, as the
# stereo front-end runs it) on the real EuRoC and KITTI frames in shared/data. Two database sizes of
# features per keyframe: 400 and 1000 (the front-end's default maximum). Writes
# $DVSLAM_OUT_DIR/bench/place.json (400) and place_1000f.json (1000).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
DATA="${DVSLAM_DATA_DIR:-$HERE/../../shared/data}"
BIN="$BUILD/bin/dvslam-bench-place"
[[ -x "$BIN" ]] || { echo "bench_place: $BIN not built (run ./dvslam build)" >&2; exit 1; }
for d in "$DATA/euroc_v101_micro/mav0/cam0/data" "$DATA/kitti_snippets"; do
  [[ -d "$d" ]] || { echo "bench_place: missing data directory $d (set DVSLAM_DATA_DIR)" >&2; exit 1; }
done
mkdir -p "$OUT"
"$BIN" \
  --images "$DATA/euroc_v101_micro/mav0/cam0/data" "$DATA/euroc_v101_micro/mav0/cam1/data" "$DATA/kitti_snippets" \
  --detector surf --max-features 1000 --keyframes 1000 --features 400 --queries 200 --k 10 --levels 5 \
  --full-tree-descriptors 1000000 --out "$OUT/place.json"
"$BIN" \
  --images "$DATA/euroc_v101_micro/mav0/cam0/data" "$DATA/euroc_v101_micro/mav0/cam1/data" "$DATA/kitti_snippets" \
  --detector surf --max-features 1000 --keyframes 1000 --features 1000 --queries 200 --k 10 --levels 5 \
  --out "$OUT/place_1000f.json"

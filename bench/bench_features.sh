#!/usr/bin/env bash
# Feature benchmarks on the shared real data (single-threaded: SURF threads = 1, cv::setNumThreads(0)):
#  - out/bench/features.json: surf, usurf (ours, library defaults: <= 1000 keypoints, 64-D, detection
#    on the image enlarged 1.5x as SIFT doubles it; descriptors on the image itself), surf128,
#    usurf128 (ours uncapped as the SIFT baseline, 128-D extended descriptor) vs OpenCV sift, orb, akaze
#    on EuRoC 752×480 frames and the KITTI pairs: median ms per image, keypoints, stereo inlier ratio on
#    the rectified KITTI pairs, speed-up and inlier ratio relative to SIFT measured in the same run.
#  - out/bench/frontend.json: per-frame cost of the full stereo front-end (rectify, SURF on both images,
#    stereo + triangulation, tracking) on a KITTI pair scaled/cropped to 640×480 and on the EuRoC
#    stereo sequence (752×480, rectified per frame), and on consecutive rendered 640×480 frames of the
#    default synthetic world (with the true motion as the prior), and on consecutive full-size pairs of
#    the two KITTI sequences (1226x370 and 1242x375, tracked with the front-end's own motion prior, no
#    odometry: the path of dvslam-sim --sequence kitti:); OpenCV SIFT on both images of the same frames
#    is the baseline measured in the same run (cpu_ratio_vs_sift_both_images).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD_DIR="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT_DIR="${DVSLAM_OUT_DIR:-$HERE/../out}"
DATA="${DVSLAM_DATA_DIR:-$HERE/../../shared/data}"
BIN="$BUILD_DIR/bin/dvslam-bench-features"
[[ -x "$BIN" ]] || { echo "bench_features: $BIN not built" >&2; exit 1; }
[[ -d "$DATA/kitti_snippets" && -d "$DATA/euroc_v101_micro" ]] || { echo "bench_features: shared data not found under $DATA" >&2; exit 1; }
mkdir -p "$OUT_DIR/bench"

"$BIN" detectors \
  --images "$DATA/euroc_v101_micro/mav0/cam0/data" "$DATA/kitti_snippets/seq00_slambook2" "$DATA/kitti_snippets/seq06_pyslam" \
  --max-images "${DVSLAM_FEATURES_MAX_IMAGES:-20}" --repeats "${DVSLAM_FEATURES_REPEATS:-3}" \
  --out "$OUT_DIR/bench/features.json"

"$BIN" frontend \
  --pair "$DATA/kitti_snippets/seq06_pyslam/kitti06-12.png" "$DATA/kitti_snippets/seq06_pyslam/kitti06-12-R.png" \
  --calib "$DATA/kitti_snippets/seq06_pyslam/calib_from_pyslam_KITTI04-12.txt" --size 640x480 \
  --euroc "$DATA/euroc_v101_micro/mav0" \
  --world office_loop \
  --kitti "$DATA/kitti_odometry_06_first51" "$DATA/kitti_raw_0005_stereo" \
  --frames "${DVSLAM_FRONTEND_FRAMES:-40}" \
  --out "$OUT_DIR/bench/frontend.json"

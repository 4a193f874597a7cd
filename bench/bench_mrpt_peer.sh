#!/usr/bin/env bash
# MRPT's EKF-SLAM (CRangeBearingKFSLAM2D) beside ours on MRCLAM dataset 6, robots 1-5 (position RMSE vs
# Vicon at the measurement instants). Optional: skipped (success) when dvslam-mrpt-peer was not built
# because libmrpt-slam-dev is absent. Writes $DVSLAM_OUT_DIR/bench/mrpt_peer.json (+ .md).
set -euo pipefail
BIN="${DVSLAM_BUILD_DIR:?}/bin/dvslam-mrpt-peer"
OUT="${DVSLAM_OUT_DIR:?}/bench"
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
DATA="${DVSLAM_DATA_DIR:-$HERE/../../shared/data}/mrclam/MRCLAM_Dataset6"
mkdir -p "$OUT"
if [[ ! -x "$BIN" ]]; then
  echo "bench_mrpt_peer: dvslam-mrpt-peer not built (MRPT not installed): skipped" >&2
  exit 0
fi
"$BIN" --dataset "mrclam:$DATA" --robot all --out "$OUT" 2>&1 | grep -E '^robot|wrote' >&2

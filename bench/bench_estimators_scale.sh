#!/usr/bin/env bash
# SLAM filters as the map grows (issue 4): median / p99 step time, peak RSS and position RMSE of every
# filter at N = 100, 1,000, 10,000 landmarks on the same synthetic world, in one run, so that the ratios
# (SEIF at 10,000 vs at 100; EKF vs SEIF at 1,000) compare figures measured under the same load.
# Filters whose cost is prohibitive at large N are skipped above a bound (listed as "skipped" in the
# JSON); a run that exceeds the time budget is cut short and flagged "truncated".
# Environment: DVSLAM_BUILD_DIR (binaries in $DVSLAM_BUILD_DIR/bin), DVSLAM_OUT_DIR (JSON in
# $DVSLAM_OUT_DIR/bench), and optionally BENCH_ESTIMATORS_LANDMARKS, _FILTERS, _STEPS, _TIME_BUDGET.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
mkdir -p "$OUT"
exec "$BUILD/bin/dvslam-bench-estimators" \
  --landmarks "${BENCH_ESTIMATORS_LANDMARKS:-100,1000,10000}" \
  --filters "${BENCH_ESTIMATORS_FILTERS:-ekf,eif,seif,svsf,asvsf}" \
  --steps "${BENCH_ESTIMATORS_STEPS:-1000}" \
  --time-budget "${BENCH_ESTIMATORS_TIME_BUDGET:-300}" \
  --max-landmarks ekf=1000,svsf=1000,asvsf=1000,eif=300 \
  --out "$OUT/estimators_scale.json"

#!/usr/bin/env bash
# Median step time (predict + sequential update of one frame) of every filter on the paper scenario,
# with both SVSF/ASVSF pseudo-inverse kinds; ratios against the EKF measured in the same run.
# Writes $DVSLAM_OUT_DIR/bench/estimators_paper.json.
set -euo pipefail
BIN="${DVSLAM_BUILD_DIR:?}/bin/dvslam-sim"
OUT="${DVSLAM_OUT_DIR:?}/bench"
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
mkdir -p "$OUT"
RUNS="${DVSLAM_BENCH_RUNS:-5}"
[[ -x "$BIN" ]] || { echo "bench_estimators_paper: $BIN missing (build first)" >&2; exit 1; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$BIN" --scenario paper --runs "$RUNS" --seed 1 --no-plots --out "$tmp/basic" >/dev/null 2>&1
"$BIN" --scenario paper --runs "$RUNS" --seed 1 --no-plots --filter svsf,asvsf \
  --config "$HERE/../tools/sim/configs/pinv_covariance.yaml" --out "$tmp/cov" >/dev/null 2>&1
python3 - "$tmp/basic/metrics.json" "$tmp/cov/metrics.json" "$OUT/estimators_paper.json" "$RUNS" <<'PY'
import json, sys
basic, cov, out, runs = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), sys.argv[3], int(sys.argv[4])
ekf = next(r for r in basic if r["filter"] == "ekf")["step_time_us_median"]
rows = []
for r, pinv in [(r, "basic") for r in basic] + [(r, "covariance") for r in cov]:
    rows.append({"filter": r["filter"], "pinv": pinv if r["filter"] in ("svsf", "asvsf") else None,
                 "step_time_us_median": r["step_time_us_median"],
                 "ratio_to_ekf": r["step_time_us_median"] / ekf if ekf else None,
                 "rmse_position": r["rmse_position"]})
json.dump({"benchmark": "estimators_paper", "scenario": "paper", "runs": runs, "baseline": "ekf",
           "results": rows}, open(out, "w"), indent=2)
for r in rows:
    print(f"[bench] {r['filter']:9s} {str(r['pinv'] or ''):10s} {r['step_time_us_median']:9.1f} us  x{r['ratio_to_ekf']:.2f} of ekf", file=sys.stderr)
PY

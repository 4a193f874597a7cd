#!/usr/bin/env bash
# Pipeline latency benchmark (issue #8): the local deployment at 10 Hz stereo 640x480 for
# $DVSLAM_BENCH_PIPELINE_S seconds — capture -> pose latency p50/p99 and per hop — with the raw
# Fast DDS publish -> receive latency of the same payloads (an image, a FeatureFrame) measured in the
# same run as the baseline. Writes $DVSLAM_OUT_DIR/bench/pipeline.json.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
SECONDS_RUN="${DVSLAM_BENCH_PIPELINE_S:-60}"
mkdir -p "$OUT"
RUN="$(mktemp -d)"
trap 'rm -rf "$RUN"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_BENCH_DOMAIN:-211}"
echo "bench_pipeline: raw DDS baseline (image, features) ..." >&2
"$BUILD/bin/dvslam-bench-transport" --payload image --count 300 --rate 10 > "$RUN/raw_image.json"
"$BUILD/bin/dvslam-bench-transport" --payload features --features 300 --count 300 --rate 10 > "$RUN/raw_features.json"
echo "bench_pipeline: local deployment for ${SECONDS_RUN} s ..." >&2
"$BUILD/bin/dvslam-launch" "$HERE/../deploy/local.yaml" --duration "$SECONDS_RUN" --out "$RUN/local" > "$RUN/launch.log" 2>&1
python3 - "$RUN" "$OUT/pipeline.json" <<'PY'
import json, sys
run, out = sys.argv[1], sys.argv[2]
s = json.load(open(f"{run}/local/summary.json"))
raw_i = json.load(open(f"{run}/raw_image.json")); raw_f = json.load(open(f"{run}/raw_features.json"))
raw_path = (raw_i["latency_ms_p50"] or 0) + (raw_f["latency_ms_p50"] or 0)
res = {
    "deployment": "local", "seconds": None, "frames_published": s["frames_published"], "frames_processed": s["frames_processed"],
    "latency_ms_p50": s["latency_ms_p50"], "latency_ms_p99": s["latency_ms_p99"], "hops": s.get("hops"),
    "per_estimator": [{k: e[k] for k in ("filter", "latency_ms_p50", "latency_ms_p99", "rmse_position")} for e in s["estimators"]],
    "baseline_raw_dds": {"image": raw_i, "features": raw_f, "image_plus_features_p50_ms": raw_path},
    "ratio_latency_p50_to_raw_transport": (s["latency_ms_p50"] / raw_path) if raw_path > 0 and s["latency_ms_p50"] else None,
    "services": s["services"],
}
json.dump(res, open(out, "w"), indent=2)
print(json.dumps({k: res[k] for k in ("latency_ms_p50", "latency_ms_p99", "hops", "ratio_latency_p50_to_raw_transport")}))
PY
echo "bench_pipeline: wrote $OUT/pipeline.json" >&2

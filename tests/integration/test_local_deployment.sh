#!/usr/bin/env bash
# The local deployment end to end on a short synthetic run (deploy/local.yaml under dvslam-launch):
# every service comes up, poses of every estimator arrive, their position RMSE against the ground
# truth is below a bound, and everything shuts down cleanly with exit code 0 and no restart.
# DVSLAM_TEST_DEPLOYMENT picks another deployment file of deploy/ (integration.mono_deployment: mono.yaml).
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
DURATION="${DVSLAM_TEST_DURATION:-30}"
BOUND="${DVSLAM_TEST_RMSE_BOUND:-0.15}"
DEPLOYMENT="${DVSLAM_TEST_DEPLOYMENT:-local.yaml}"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
echo "deployment $DEPLOYMENT for ${DURATION} s on domain $DVSLAM_DOMAIN_ID"
"$BIN/dvslam-launch" "$SRC/deploy/$DEPLOYMENT" --duration "$DURATION" --timeout $((DURATION + 90)) --out "$OUT" > "$OUT/launch.log" 2>&1 || {
  rc=$?; tail -40 "$OUT/launch.log"; echo "FAIL: dvslam-launch exited with $rc"; exit 1; }
python3 - "$OUT/summary.json" "$BOUND" "$DURATION" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); bound = float(sys.argv[2]); duration = float(sys.argv[3])
bad = []
for svc in s["services"]:
    print(f"  service {svc['name']:18s} exit {svc['exit_code']} restarts {svc['restarts']} cpu {svc['cpu_s']:.1f} s")
    if svc["exit_code"] != 0 or svc["restarts"] != 0: bad.append(f"{svc['name']} exit {svc['exit_code']} restarts {svc['restarts']}")
min_poses = int(0.5 * 10 * duration)  # 10 Hz camera; allow a slow start
for e in s["estimators"]:
    print(f"  estimator {e['filter']:8s} poses {e['poses']} rmse_position {e['rmse_position']:.3f} m")
    if e["poses"] < min_poses: bad.append(f"{e['filter']}: {e['poses']} poses < {min_poses}")
    if not (e["rmse_position"] is not None and e["rmse_position"] <= bound): bad.append(f"{e['filter']}: rmse {e['rmse_position']} > {bound}")
if len(s["estimators"]) < 2: bad.append("fewer than 2 estimators evaluated")
print(f"  frames published {s['frames_published']} processed {s['frames_processed']}, latency p50 {s['latency_ms_p50']:.1f} ms")
# The per-hop latencies (the front-end hop comes from the estimators' diagnostics): both measured, and
# neither longer than the whole capture -> pose latency.
h = s["hops"]
print(f"  hops p50: capture -> features {h['capture_to_features_ms_p50']} ms, features -> pose {h['features_to_pose_ms_p50']} ms")
for k in ("capture_to_features_ms_p50", "features_to_pose_ms_p50"):
    if not (isinstance(h[k], (int, float)) and 0 < h[k] <= s["latency_ms_p50"]): bad.append(f"hops.{k} = {h[k]} (end to end {s['latency_ms_p50']})")
if bad:
    print("FAIL: " + "; ".join(bad)); sys.exit(1)
print("PASS: deployment")
PY
# Each estimator wrote its map at shutdown beside its checkpoints (map.save_on_exit), and it loads.
for inst in $(python3 -c "import json,sys; print(' '.join(e['filter'] for e in json.load(open(sys.argv[1]))['estimators']))" "$OUT/summary.json"); do
  map="$OUT/state/$inst.map"
  [[ -f "$map" ]] || { ls -la "$OUT/state" || true; echo "FAIL: no map $map"; exit 1; }
  "$BIN/dvslam-map" info "$map" > "$OUT/$inst.map.json" || { echo "FAIL: dvslam-map info $map"; exit 1; }
  python3 - "$OUT/$inst.map.json" "$inst" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
print(f"  map {sys.argv[2]}: {j['landmarks']} landmarks, {j['with_descriptor']} with descriptors, {j['file_bytes']} bytes")
if j["landmarks"] < 50 or j["source_instance"] != sys.argv[2]:
    print("FAIL: map " + sys.argv[2] + ": " + json.dumps(j)); sys.exit(1)
PY
done
echo "PASS: maps"

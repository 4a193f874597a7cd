#!/usr/bin/env bash
# A rogue participant on the pipeline's domain (loopback only) sends malformed samples on every topic
# while the local deployment runs: every service must stay up (exit 0, no restart), reject and count
# them (rejected counters on rt/dvslam/status), and the estimate must stay within the clean bound.
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}"
DURATION="${DVSLAM_TEST_DURATION:-40}"
BOUND="${DVSLAM_TEST_RMSE_BOUND:-0.15}"
OUT="$(mktemp -d)"
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
echo "local deployment for ${DURATION} s with a rogue publisher (domain $DVSLAM_DOMAIN_ID)"
"$BIN/bin/dvslam-launch" "$SRC/deploy/local.yaml" --duration "$DURATION" --timeout $((DURATION + 90)) --out "$OUT" \
  > "$OUT/launch.log" 2>&1 &
LAUNCH=$!
sleep 8
"$BIN/tests/rogue_publisher" --duration $((DURATION - 15)) --period 0.2 | tee "$OUT/rogue.log"
if ! wait "$LAUNCH"; then tail -40 "$OUT/launch.log"; echo "FAIL: dvslam-launch failed"; exit 1; fi
python3 - "$OUT/summary.json" "$BOUND" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); bound = float(sys.argv[2]); bad = []
for svc in s["services"]:
    if svc["exit_code"] != 0 or svc["restarts"] != 0: bad.append(f"{svc['name']} exit {svc['exit_code']} restarts {svc['restarts']}")
st = s.get("status", {})
for name, v in sorted(st.items()):
    rej = {k: c for k, c in v["counters"].items() if k.startswith("rejected")}
    print(f"  {name:16s} received {v['received']:6d} rejected {v['rejected']:5d} {rej}")
for name in ("frontend", "estimator-ekf", "estimator-asvsf", "place"):
    if st.get(name, {}).get("rejected", 0) == 0: bad.append(f"{name} counted no rejected sample")
for e in s["estimators"]:
    print(f"  {e['filter']:6s} poses {e['poses']} rmse_position {e['rmse_position']}")
    if e["rmse_position"] is None or e["rmse_position"] > bound: bad.append(f"{e['filter']} rmse {e['rmse_position']} > {bound}")
if bad: print("FAIL: " + "; ".join(bad)); sys.exit(1)
print("PASS: malformed samples rejected and counted, every service up, estimate within bound")
PY

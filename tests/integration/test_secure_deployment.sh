#!/usr/bin/env bash
# The secure local deployment end to end (deploy/secure/local.yaml: DDS Security with PKI-DH
# authentication, per-topic access control, encrypted discovery and payloads) on freshly generated
# material: every service exits 0 without restart, every estimator publishes poses within an RMSE
# bound — and while it runs, a participant WITHOUT a certificate on the same domain and host matches
# no writer and receives nothing on rt/dvslam/ekf/pose, while a certified one (the evaluator's
# identity) receives the poses at the same time.
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
PEER="${DVSLAM_BINARY_DIR:?}/tests/secure_peer"
DURATION="${DVSLAM_TEST_DURATION:-25}"
BOUND="${DVSLAM_TEST_RMSE_BOUND:-0.15}"
LISTEN=12
OUT="$(mktemp -d)"
launch_pid=""
cleanup() {
  [ -n "$launch_pid" ] && kill "$launch_pid" 2>/dev/null && wait "$launch_pid" 2>/dev/null
  rm -rf "$OUT"
}
trap cleanup EXIT
[ -x "$PEER" ] || { echo "FAIL: $PEER missing (build target secure_peer)"; exit 1; }
"$SRC/deploy/security/make_security.sh" "$OUT/security" > "$OUT/make_security.log" 2>&1 || {
  cat "$OUT/make_security.log"; echo "FAIL: make_security.sh"; exit 1; }
attempt() {
  rm -rf "$OUT/run"
  export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
  echo "secure local deployment for ${DURATION} s on domain $DVSLAM_DOMAIN_ID"
  DVSLAM_SECURITY_DIR="$OUT/security" "$BIN/dvslam-launch" "$SRC/deploy/secure/local.yaml" --duration "$DURATION" \
    --timeout $((DURATION + 90)) --out "$OUT/run" > "$OUT/launch.log" 2>&1 &
  launch_pid=$!
  # Listen once poses flow (startup delay 3 s + first frames), for LISTEN s, well inside the run.
  sleep 6
  "$PEER" --domain "$DVSLAM_DOMAIN_ID" --profile dvslam_local --listen-pose "$LISTEN" > "$OUT/plain.txt" 2>&1 &
  local plain_pid=$!
  "$PEER" --domain "$DVSLAM_DOMAIN_ID" --profile dvslam_local --listen-pose "$LISTEN" \
    --security-dir "$OUT/security" --identity evaluator > "$OUT/certified.txt" 2>&1 &
  local cert_pid=$!
  wait "$plain_pid" || true
  wait "$cert_pid" || true
  local rc=0
  wait "$launch_pid" || rc=$?
  launch_pid=""
  echo "  participant without certificate: $(tail -1 "$OUT/plain.txt")"
  echo "  certified participant (evaluator identity): $(tail -1 "$OUT/certified.txt")"
  if [ "$rc" != 0 ]; then tail -40 "$OUT/launch.log"; echo "FAIL: dvslam-launch exited with $rc"; return 1; fi
  check
}
check() {
python3 - "$OUT/run/summary.json" "$BOUND" "$DURATION" "$OUT/plain.txt" "$OUT/certified.txt" "$LISTEN" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1])); bound = float(sys.argv[2]); duration = float(sys.argv[3]); listen = float(sys.argv[6])
bad = []
for svc in s["services"]:
    print(f"  service {svc['name']:18s} exit {svc['exit_code']} restarts {svc['restarts']} cpu {svc['cpu_s']:.1f} s")
    if svc["exit_code"] != 0 or svc["restarts"] != 0: bad.append(f"{svc['name']} exit {svc['exit_code']} restarts {svc['restarts']}")
if len(s["services"]) != 7: bad.append(f"{len(s['services'])} services reported, expected 7")
min_poses = int(0.5 * 10 * duration)  # 10 Hz camera; allow a slow start
for e in s["estimators"]:
    rmse = "n/a" if e["rmse_position"] is None else f"{e['rmse_position']:.3f} m"
    print(f"  estimator {e['filter']:8s} poses {e['poses']} rmse_position {rmse}")
    if e["poses"] < min_poses: bad.append(f"{e['filter']}: {e['poses']} poses < {min_poses}")
    if not (e["rmse_position"] is not None and e["rmse_position"] <= bound): bad.append(f"{e['filter']}: rmse {e['rmse_position']} > {bound}")
if len(s["estimators"]) != 3: bad.append(f"{len(s['estimators'])} estimators evaluated, expected 3")
print(f"  frames published {s['frames_published']} processed {s['frames_processed']}, latency p50 {s['latency_ms_p50']:.1f} ms p99 {s['latency_ms_p99']:.1f} ms")
def peer(path):
    m = re.search(r"pose received (\d+) max_matched (\d+)", open(path).read())
    return (int(m.group(1)), int(m.group(2))) if m else None
plain, cert = peer(sys.argv[4]), peer(sys.argv[5])
if plain is None: bad.append("the participant without certificate did not run: " + open(sys.argv[4]).read()[-300:])
elif plain != (0, 0): bad.append(f"the participant without certificate received {plain[0]} poses from {plain[1]} writers")
# Control: in the same window a certified reader gets the poses (the topic was live).
if cert is None: bad.append("the certified participant did not run: " + open(sys.argv[5]).read()[-300:])
elif cert[1] < 1 or cert[0] < int(0.3 * 10 * listen): bad.append(f"the certified participant received only {cert[0]} poses from {cert[1]} writers")
if bad:
    print("FAIL: " + "; ".join(bad))
    # Known Fast DDS 2.9 defect: now and then one pair of secure participants never authenticates, so
    # one estimator gets no frames while the others run (exit 3: retried once, reported loudly).
    stuck = [e for e in s["estimators"] if e["poses"] == 0] and any(e["poses"] >= min_poses for e in s["estimators"])
    sys.exit(3 if stuck and (plain == (0, 0)) else 1)
print("PASS: secure local deployment; a participant without certificate received nothing")
PY
}
rc=0
attempt || rc=$?
if [ "$rc" = 3 ]; then
  echo "WARNING: an estimator got no frames (a pair of secure participants never authenticated, a known Fast DDS 2.9 defect); retrying once"
  rc=0
  attempt || rc=$?
fi
exit "$rc"

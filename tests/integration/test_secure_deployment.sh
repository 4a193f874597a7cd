#!/usr/bin/env bash
# The secure local deployment end to end (deploy/secure/local.yaml: DDS Security with PKI-DH
# authentication, per-topic access control, encrypted discovery and payloads) on freshly generated
# material: every service exits 0 without restart, every estimator publishes poses within an RMSE
# bound — and while it runs, a participant WITHOUT a certificate on the same domain and host matches
# no writer and receives nothing on rt/dvslam/ekf/pose, while a certified one (the evaluator's
# identity) receives the poses at the same time. Every pair of secure participants authenticates
# (each service's last status: transport.unauthenticated 0), and the secure participants run UDP
# only although the profile (dvslam_local) has shared memory: over SHM, Fast DDS 2.9 handshakes
# stalled for good between some pairs (8 pairs in 12 runs; 0 of 1078 handshakes in 22 runs over UDP).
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
  echo "  participant without certificate: $(grep -h "pose received" "$OUT/plain.txt" | tail -1)"
  echo "  certified participant (evaluator identity): $(grep -h "pose received\|unauthenticated" "$OUT/certified.txt" | tr '\n' ' ')"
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
# Every secure pair authenticated: no service reports a peer whose handshake never completed.
unauth = {n: st["counters"].get("transport.unauthenticated") for n, st in s.get("status", {}).items()}
print("  unauthenticated peers per service (last status): " + ", ".join(f"{n} {v}" for n, v in sorted(unauth.items())))
if len(unauth) != 7: bad.append(f"the evaluator has the status of {len(unauth)} of the 7 services")
for n, v in unauth.items():
    if v is None: bad.append(f"{n}: no transport.unauthenticated counter")
    elif v != 0: bad.append(f"{n}: {v} peers never authenticated")
print(f"  frames published {s['frames_published']} processed {s['frames_processed']}, latency p50 {s['latency_ms_p50']:.1f} ms p99 {s['latency_ms_p99']:.1f} ms")
def peer(path):
    m = re.search(r"pose received (\d+) max_matched (\d+)", open(path).read())
    return (int(m.group(1)), int(m.group(2))) if m else None
plain, cert = peer(sys.argv[4]), peer(sys.argv[5])
def transports(path):
    m = re.search(r"transports udp (\d+) shm (\d+)", open(path).read())
    return (int(m.group(1)), int(m.group(2))) if m else None
# Same profile (dvslam_local: SHM + UDP): the plain participant keeps shared memory, the secure one runs UDP only.
tp, tc = transports(sys.argv[4]), transports(sys.argv[5])
print(f"  transports (udp, shm): plain {tp}, secure {tc}")
if tc is None or tc[0] < 1 or tc[1] != 0: bad.append(f"the secure participant's transports (udp, shm) are {tc}, expected UDP only")
m = re.search(r"unauthenticated (\d+)", open(sys.argv[5]).read())
if m is None or int(m.group(1)) != 0: bad.append("the certified participant has peers that never authenticated: " + (m.group(0) if m else "no report"))
if tp is None or tp[1] < 1: bad.append(f"the plain participant's transports (udp, shm) are {tp}, expected shared memory too")
if plain is None: bad.append("the participant without certificate did not run: " + open(sys.argv[4]).read()[-300:])
elif plain != (0, 0): bad.append(f"the participant without certificate received {plain[0]} poses from {plain[1]} writers")
# Control: in the same window a certified reader gets the poses (the topic was live).
if cert is None: bad.append("the certified participant did not run: " + open(sys.argv[5]).read()[-300:])
elif cert[1] < 1 or cert[0] < int(0.3 * 10 * listen): bad.append(f"the certified participant received only {cert[0]} poses from {cert[1]} writers")
if bad:
    print("FAIL: " + "; ".join(bad))
    sys.exit(1)
print("PASS: secure local deployment; a participant without certificate received nothing")
PY
}
attempt

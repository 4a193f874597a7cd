#!/usr/bin/env bash
# The split deployment across two network namespaces joined by a veth pair (addresses assigned here):
# the robot runs the drivers (deploy/robot.yaml: camera + odometry), the backend runs the front-end and
# the estimators with the evaluator (deploy/backend.yaml). Once with multicast discovery, once with a
# Fast DDS Discovery Server on the backend (deploy/backend-ds.yaml) and no multicast route at all.
# Asserts: poses of every estimator arrive on the backend, RMSE below a bound, clean exits.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
DURATION="${DVSLAM_TEST_DURATION:-20}"
BOUND="${DVSLAM_TEST_RMSE_BOUND:-0.15}"
source "$HERE/netns_lib.sh"
netns_setup s
OUT="$(mktemp -d)"
trap 'netns_cleanup; rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"

check_summary() {  # <summary.json> <label>
  python3 - "$1" "$BOUND" "$DURATION" "$2" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); bound = float(sys.argv[2]); duration = float(sys.argv[3]); label = sys.argv[4]
bad = []
for svc in s["services"]:
    if svc["exit_code"] != 0: bad.append(f"{svc['name']} exit {svc['exit_code']}")
min_poses = int(0.5 * 10 * duration)
for e in s["estimators"]:
    print(f"  [{label}] {e['filter']:6s} poses {e['poses']:4d}  rmse_position {e['rmse_position']:.3f} m  latency p50 {e['latency_ms_p50']:.1f} ms")
    if e["poses"] < min_poses: bad.append(f"{e['filter']}: {e['poses']} poses < {min_poses}")
    if e["rmse_position"] is None or e["rmse_position"] > bound: bad.append(f"{e['filter']}: rmse {e['rmse_position']} > {bound}")
print(f"  [{label}] frames published {s['frames_published']} processed {s['frames_processed']} (seen from the backend)")
if not s["estimators"]: bad.append("no estimator evaluated")
if bad: print(f"FAIL [{label}]: " + "; ".join(bad)); sys.exit(1)
PY
}

run_split() {  # <label> <backend deployment> [robot env...]
  local label="$1" backend="$2"; shift 2
  echo "== $label: backend $(basename "$backend"), robot deploy/robot.yaml, ${DURATION} s"
  in_backend "$BIN/dvslam-launch" "$backend" --duration $((DURATION + 12)) --timeout $((DURATION + 120)) --out "$OUT/$label-backend" \
    > "$OUT/$label-backend.log" 2>&1 &
  local backend_pid=$!
  sleep 4
  if ! in_robot env "$@" "$BIN/dvslam-launch" "$SRC/deploy/robot.yaml" --duration "$DURATION" --timeout $((DURATION + 60)) \
      --out "$OUT/$label-robot" > "$OUT/$label-robot.log" 2>&1; then
    tail -20 "$OUT/$label-robot.log"; echo "FAIL [$label]: robot launcher failed"; exit 1
  fi
  if ! wait "$backend_pid"; then tail -30 "$OUT/$label-backend.log"; echo "FAIL [$label]: backend launcher failed"; exit 1; fi
  check_summary "$OUT/$label-backend/summary.json" "$label" || { tail -30 "$OUT/$label-backend.log"; exit 1; }
}

run_split multicast "$SRC/deploy/backend.yaml"

# No multicast at all: only the Discovery Server on the backend connects the participants.
ip -n "$NS_ROBOT" route del 224.0.0.0/4 dev "$VETH_R"
ip -n "$NS_BACKEND" route del 224.0.0.0/4 dev "$VETH_B"
run_split discovery-server "$SRC/deploy/backend-ds.yaml" DVSLAM_DISCOVERY_SERVER="$BACKEND_IP:11811"
echo "PASS: split deployment across network namespaces (multicast and discovery server)"

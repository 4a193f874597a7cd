#!/usr/bin/env bash
# The image's default command: `docker run dvslam:latest` with no arguments runs the demo (the local
# deployment: two laps of the synthetic world, EKF, SEIF and ASVSF side by side) and writes the summary
# into the volume at /data. Asserts: exit 0, summary.json and trajectory.png in the volume, poses of
# the three estimators with a position RMSE below the bound of the host's local-deployment test; and a
# shared-memory profile in docker's default 64 MB /dev/shm is warned about (its processes would die of
# SIGBUS, which is why the default command runs over UDP on loopback).
# With DVSLAM_DOCKER_HOST_SUMMARY=<a host demo's summary.json> it also prints the ratio of the RMSEs.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
BOUND="${DVSLAM_TEST_RMSE_BOUND:-0.15}"
N=demo$$
OUT="$(mktemp -d)"
trap 'dk volume rm "$N" > /dev/null 2>&1 || true; rm -rf "$OUT"' EXIT

t0="$(now_s)"
# Exactly as a user runs it (no --network: the engine's default; here the container's own namespace
# with loopback only), on the test's DDS domain.
rc=0
dk run --rm -e DVSLAM_DOMAIN_ID="$DK_DOMAIN" -v "$N:/data" "$IMAGE" > "$OUT/run.log" 2>&1 || rc=$?
[[ $rc == 0 ]] || { tail -30 "$OUT/run.log"; echo "FAIL: docker run $IMAGE exited with $rc"; exit 1; }
echo "[demo] docker run $IMAGE: $(since "$t0") s"
grep -A12 "^ *filter\|^ *estimator" "$OUT/run.log" | head -12 || true
dk run --rm --network none -v "$N:/data" "$IMAGE" sh -c 'cat /data/out/demo/summary.json; test -s /data/out/demo/trajectory.png' \
  > "$OUT/summary.json" || { echo "FAIL: no summary.json / trajectory.png in the volume"; exit 1; }
python3 - "$OUT/summary.json" "$BOUND" "${DVSLAM_DOCKER_HOST_SUMMARY:-}" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); bound = float(sys.argv[2])
host = {e["filter"]: e["rmse_position"] for e in json.load(open(sys.argv[3]))["estimators"]} if sys.argv[3] else {}
bad = []
for svc in s["services"]:
    if svc["exit_code"] != 0 or svc["restarts"] != 0: bad.append(f"{svc['name']} exit {svc['exit_code']} restarts {svc['restarts']}")
for e in s["estimators"]:
    r = e["rmse_position"]
    extra = f" (host {host[e['filter']]:.3f} m, ratio {r / host[e['filter']]:.2f})" if r is not None and e["filter"] in host else ""
    print(f"[demo] {e['filter']:6s} poses {e['poses']:5d} rmse_position {r if r is None else round(r, 3)} m{extra}")
    if e["poses"] < 100: bad.append(f"{e['filter']}: {e['poses']} poses")
    if r is None or r > bound: bad.append(f"{e['filter']}: rmse {r} > {bound}")
if len(s["estimators"]) != 3: bad.append(f"{len(s['estimators'])} estimators evaluated, expected 3")
if bad: print("FAIL: " + "; ".join(bad)); sys.exit(1)
PY
# The shared-memory profile in docker's default /dev/shm (64 MB) is diagnosed before anything dies.
warn="$(dk run --rm --network none -e DVSLAM_TRANSPORT_PROFILE=dvslam_local "$IMAGE" dvslam-odometry-bridge \
          --config deploy/config/odometry_synthetic.yaml --print-config 2>&1 | grep -m1 "dies of SIGBUS" || true)"
[[ -n "$warn" ]] || { echo "FAIL: no warning for shared memory in a 64 MB /dev/shm"; exit 1; }
echo "[demo] dvslam_local in docker's default /dev/shm: ${warn#*] }"
echo "PASS: docker run $IMAGE (no arguments) ran the demo and wrote its summary to the volume"

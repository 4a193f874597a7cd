#!/usr/bin/env bash
# A deployment whose services cannot discover each other is diagnosed on the status topic within 10 s:
# the mismatch of the issue, reproduced with containers on host networking — the drivers' launcher with
# dvslam_wifi (every interface, no shared memory; the profile deploy/robot.yaml names) and an estimator
# with dvslam_local (shared memory + UDP on 127.0.0.1). It never matches the drivers' odometry and
# ground truth: within 10 s of its start its status must count streams without writer
# (transport.no_writer) and name rt/dvslam/odom in its message, and its log must warn. Control: the
# same estimator with the drivers' profile does not name the drivers' streams (odometry, ground truth).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
P=mismatch$$
OUT="$(mktemp -d)"
trap 'dk rm -f "$P-drivers" "$P-ekf" "$P-ekf-ok" > /dev/null 2>&1 || true; rm -rf "$OUT"' EXIT
run() {  # <name> <profile> args...: a container on the test engine's host network, like the compose files'
  local name="$1" profile="$2"; shift 2
  dk run -d --name "$name" --network host --ipc host -e DVSLAM_DOMAIN_ID="$DK_DOMAIN" -e DVSLAM_TRANSPORT_PROFILE="$profile" \
    "$IMAGE" "$@" > /dev/null
}
run "$P-drivers" dvslam_wifi dvslam-launch deploy/robot.yaml --out /tmp/robot
sleep 3
t0="$(now_s)"
run "$P-ekf" dvslam_local dvslam-estimator --config deploy/config/estimator_ekf.yaml --name estimator-ekf
fail=0
# The first status past the grace period, then 2 s more: the readers were created a few ms apart.
if probe --profile dvslam_local --estimators "" --until estimator-ekf:transport.no_writer\>=1 --timeout 10 --linger 2 \
     > "$OUT/probe.txt" 2>&1; then
  echo "[mismatch] diagnosed $(since "$t0") s after the estimator's start: $(grep '^met' "$OUT/probe.txt")"
  last="$(grep "^status estimator-ekf " "$OUT/probe.txt" | tail -1)"
  echo "[mismatch] its status 2 s later: $last"
  grep -q "no writer of .*rt/dvslam/odom (" <<<"$last" || { echo "FAIL: the status message does not name rt/dvslam/odom"; fail=1; }
else
  cat "$OUT/probe.txt"; echo "FAIL: no diagnosis on the status topic within 10 s"; fail=1
fi
sleep 1
warn="$(dk logs "$P-ekf" 2>&1 | grep -m1 "no writer of rt/dvslam/odom" || true)"
[[ -n "$warn" ]] && echo "[mismatch] estimator log: ${warn#*] }" || { dk logs --tail 20 "$P-ekf"; echo "FAIL: the estimator's log does not warn"; fail=1; }
# Control: the drivers' own profile. The estimator matches their odometry and ground truth; what it
# still lacks are the writers this test does not start (features, place matches).
run "$P-ekf-ok" dvslam_wifi dvslam-estimator --config deploy/config/estimator_ekf.yaml --name estimator-ekf-ok
if probe --profile dvslam_wifi --estimators "" --until estimator-ekf-ok:transport.no_writer\>=1 --timeout 15 --linger 2 \
     > "$OUT/control.txt" 2>&1; then
  ok="$(grep "^status estimator-ekf-ok " "$OUT/control.txt" | tail -1)"
  echo "[mismatch] control with matching profiles: $ok"
  if grep -q "rt/dvslam/odom\|rt/dvslam/ground_truth" <<<"$ok"; then echo "FAIL: the control estimator misses the drivers' streams"; fail=1; fi
  grep -q "rt/dvslam/features" <<<"$ok" || { echo "FAIL: the control estimator does not report the missing features"; fail=1; }
else
  cat "$OUT/control.txt"; dk logs --tail 20 "$P-ekf-ok"; echo "FAIL: no status of the control estimator"; fail=1
fi
[[ $fail == 0 ]] && echo "PASS: mismatched transport profiles are diagnosed on the status topic within 10 s"
exit "$fail"

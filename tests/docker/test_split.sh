#!/usr/bin/env bash
# (b) the split compose files with the Discovery Server: deploy/compose/backend.yml (the server and the
# backend programs, clients of 127.0.0.1:11811) and deploy/compose/robot.yml (the drivers, clients of
# DVSLAM_BACKEND:11811, here the engine namespace's LAN address), both with host networking in the test
# engine. Twice: the robot's containers started first, then last. Each time our reader (a client of
# the same server) must get poses of every estimator within 60 s of the second compose file's start.
# Cyclone DDS is not used here: a Discovery Server's clients announce themselves only to the server
# (Fast DDS's own protocol), so a reader with standard discovery never sees them.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
R=robot$$
B=backend$$
OUT="$(mktemp -d)"
down_all() { compose_down "$R" robot.yml; compose_down "$B" backend.yml; }
trap 'DVSLAM_BACKEND=$DK_IP down_all; rm -rf "$OUT"' EXIT
export DVSLAM_BACKEND="$DK_IP"

up() {  # <project> <file>
  compose "$1" "$2" up -d 2> "$OUT/up.log" || { cat "$OUT/up.log"; echo "FAIL: compose up $2"; exit 1; }
}

run_order() {  # <label> <first project> <first file> <second project> <second file>
  local label="$1"
  echo "== [$label] $3 first, $5 10 s later"
  up "$2" "$3"
  sleep 10
  local t0
  t0="$(now_s)"
  up "$4" "$5"
  if ! probe --profile dvslam_wifi --discovery-server 127.0.0.1:11811 --poses 5 --timeout 60 > "$OUT/probe-$label.txt" 2>&1; then
    cat "$OUT/probe-$label.txt"
    for c in "${R}_drivers_1" "${B}_discovery_1" "${B}_estimator-ekf_1"; do echo "--- $c"; dk logs --tail 15 "$c" 2>&1; done
    echo "FAIL [$label]: no poses of every estimator within 60 s"; exit 1
  fi
  grep -E "^(poses|summary)" "$OUT/probe-$label.txt" | sed "s/^/[$label] probe: /"
  echo "[$label] poses of every estimator $(since "$t0") s after the second compose up"
  down_all
}

run_order robot-first "$R" robot.yml "$B" backend.yml
run_order robot-last "$B" backend.yml "$R" robot.yml
echo "PASS: split compose files with the Discovery Server, the robot started first and last"

#!/usr/bin/env bash
# (a) deploy/compose/single-host.yml in the test engine: poses of every estimator within 60 s, read
# outside the containers by our own reader (tests/deploy_probe) and by Cyclone DDS (tests/cyclone_echo,
# types from its own idlc, as in the interop test). The drivers' launcher runs deploy/robot.yaml
# (dvslam_wifi) under the containers' DVSLAM_TRANSPORT_PROFILE=dvslam_local: the environment wins,
# and the launcher says so.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
P=single$$
OUT="$(mktemp -d)"
trap 'compose_down $P single-host.yml; rm -rf "$OUT"' EXIT
ESTIMATORS=(ekf seif asvsf)

t0="$(now_s)"
compose "$P" single-host.yml up -d 2> "$OUT/up.log" || { cat "$OUT/up.log"; echo "FAIL: compose up"; exit 1; }
echo "[a] compose up -d: 6 containers in $(since "$t0") s"
probe --poses 5 --timeout 60 > "$OUT/probe.txt" 2>&1 &
probe_pid=$!
cyclone_pids=()
for e in "${ESTIMATORS[@]}"; do
  in_ns env CYCLONEDDS_URI="file://$SRC/tests/interop/cyclone_loopback.xml" "$BUILD/tests/cyclone_echo" --domain "$DK_DOMAIN" \
    --pose-topic "rt/dvslam/$e/pose" --count 5 --timeout 60 > "$OUT/cyclone-$e.txt" 2>&1 &
  cyclone_pids+=($!)
done
fail=0
wait "$probe_pid" || fail=1
echo "[a] our reader: 5 poses of every estimator $(since "$t0") s after compose up started"
grep -E "^(pose|poses|summary)" "$OUT/probe.txt" | sed 's/^/[a] probe: /'
[[ $fail == 0 ]] || echo "FAIL: our reader did not get 5 poses of every estimator within 60 s"
for i in "${!ESTIMATORS[@]}"; do
  e="${ESTIMATORS[$i]}"
  if wait "${cyclone_pids[$i]}"; then echo "[a] cyclone: $(tail -1 "$OUT/cyclone-$e.txt") on rt/dvslam/$e/pose"
  else tail -3 "$OUT/cyclone-$e.txt"; echo "FAIL: Cyclone DDS did not read 5 poses of $e and 5 odometry samples"; fail=1; fi
done
logs="$(dk logs "${P}_drivers_1" 2>&1)"
if ! grep -q "transport.profile = dvslam_local from DVSLAM_TRANSPORT_PROFILE (the deployment file has dvslam_wifi)" <<<"$logs"; then
  echo "$logs" | head -20; echo "FAIL: the drivers' launcher does not report the environment's profile over the file's"; fail=1
fi
if [[ $fail != 0 ]]; then
  for c in drivers frontend estimator-ekf; do echo "--- $c"; dk logs --tail 15 "${P}_${c}_1" 2>&1; done
  exit 1
fi
echo "PASS: single-host compose: poses of ${ESTIMATORS[*]} read by our reader and by Cyclone DDS"

#!/usr/bin/env bash
# The no-multicast secure variant (deploy/secure/backend-ds.yaml): Fast DDS 2.9 cannot combine DDS
# Security with a Discovery Server, so secure hosts discover each other through unicast peers
# (DVSLAM_PEERS). Robot and backend in two network namespaces, each given the other's address:
# certified participants exchange odometry, and a capture on the link shows not one multicast packet
# (discovery was unicast only). Also: the transport refuses security + Discovery Server clearly.
set -euo pipefail
source "${DVSLAM_SOURCE_DIR:?}/tests/system/netns_lib.sh"
PEER="${DVSLAM_BINARY_DIR:?}/tests/secure_peer"
WORK="$(mktemp -d)"
netns_setup sp
trap 'netns_cleanup; rm -rf "$WORK"' EXIT
command -v tcpdump >/dev/null || { echo "FAIL: tcpdump missing (./dvslam deps installs it)"; exit 1; }
"$DVSLAM_SOURCE_DIR/deploy/security/make_security.sh" "$WORK/security" 2>/dev/null
S="$WORK/security"
D=$((20 + RANDOM % 60))
in_backend timeout 12 tcpdump -n -i "$VETH_B" -U -w "$WORK/link.pcap" udp 2>/dev/null &
tcpdump_pid=$!
sleep 1
in_backend env DVSLAM_PEERS="$ROBOT_IP" "$PEER" --domain "$D" --profile dvslam_udp --listen-odom 8 \
  --security-dir "$S" --identity estimator_ekf > "$WORK/backend.txt" 2>&1 &
listener=$!
sleep 0.3
in_robot env DVSLAM_PEERS="$BACKEND_IP" "$PEER" --domain "$D" --profile dvslam_udp --publish-odom 10 --wait-match 6 \
  --security-dir "$S" --identity odometry_bridge > "$WORK/robot.txt" 2>&1 || true
wait "$listener" || true
sleep 0.5
kill -INT "$tcpdump_pid" 2>/dev/null || true
wait "$tcpdump_pid" || true
multicast=$(tcpdump -n -r "$WORK/link.pcap" 'dst net 224.0.0.0/4' 2>/dev/null | wc -l)
unicast=$(tcpdump -n -r "$WORK/link.pcap" 'not dst net 224.0.0.0/4' 2>/dev/null | wc -l)
echo "[secure peers] robot: $(tr '\n' ' ' < "$WORK/robot.txt")| backend: $(tr '\n' ' ' < "$WORK/backend.txt")| link: $unicast unicast, $multicast multicast packets"
fail=0
grep -q "matched 1" "$WORK/robot.txt" || { echo "FAIL: the robot's writer did not match the backend's reader"; fail=1; }
grep -q "received 10 marked 10" "$WORK/backend.txt" || { echo "FAIL: the backend did not receive the 10 samples"; fail=1; }
[ "$multicast" = 0 ] || { echo "FAIL: $multicast multicast packets on the link (discovery was not unicast only)"; fail=1; }
[ "$unicast" -gt 20 ] || { echo "FAIL: only $unicast unicast packets captured"; fail=1; }
# Security with a Discovery Server is refused with a clear message (Fast DDS 2.9 would abort).
out="$(DVSLAM_DISCOVERY_SERVER=127.0.0.1:11811 "$PEER" --domain "$D" --listen-odom 1 --security-dir "$S" --identity estimator_ekf 2>&1 || true)"
echo "$out" | grep -q "not supported by Fast DDS 2.9" || { echo "FAIL: security + Discovery Server not refused: $out"; fail=1; }
[ "$fail" = 0 ] && echo "PASS: secure discovery over unicast peers, no multicast on the link"
exit "$fail"

#!/usr/bin/env bash
# Two hosts in network namespaces: a publisher on the robot reaches a subscriber on the backend over
# the veth link, once with multicast discovery and once through a Fast DDS Discovery Server running
# on the backend (no multicast route at all in that case).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BIN="${DVSLAM_BINARY_DIR:?}/tests"
source "$HERE/netns_lib.sh"
netns_setup d

peer() { echo "$BIN/secure_peer --domain 7 --profile dvslam_udp $*"; }

echo "== multicast discovery"
in_backend $(peer --listen-odom 6) > /tmp/netns_listen_$$ 2>&1 &
sleep 0.5
in_robot $(peer --publish-odom 20 --wait-match 5)
wait
cat /tmp/netns_listen_$$
grep -q "received 20 marked 20" /tmp/netns_listen_$$ || { echo "FAIL: multicast discovery across the link"; exit 1; }

echo "== discovery server (no multicast)"
ip -n "$NS_ROBOT" route del 224.0.0.0/4 dev "$VETH_R"
ip -n "$NS_BACKEND" route del 224.0.0.0/4 dev "$VETH_B"
in_backend fastdds discovery -i 0 -l "$BACKEND_IP" -p 11811 > /tmp/netns_ds_$$ 2>&1 &
sleep 1
export DVSLAM_DISCOVERY_SERVER="$BACKEND_IP:11811"
in_backend $(peer --listen-odom 6) > /tmp/netns_listen_$$ 2>&1 &
LISTENER=$!
sleep 0.5
in_robot $(peer --publish-odom 20 --wait-match 5)
wait $LISTENER
cat /tmp/netns_listen_$$
grep -q "received 20 marked 20" /tmp/netns_listen_$$ || { echo "FAIL: discovery server across the link"; cat /tmp/netns_ds_$$; exit 1; }
rm -f /tmp/netns_listen_$$ /tmp/netns_ds_$$
echo "PASS: multicast and discovery-server discovery across network namespaces"

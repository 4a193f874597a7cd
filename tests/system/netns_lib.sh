#!/usr/bin/env bash
# Network namespaces for system tests: two hosts, "robot" and "backend", joined by a veth pair with
# private addresses this script assigns (10.<a>.<b>.1 robot, .2 backend; /24). Nothing outside the
# namespaces is touched or reached. Source it, then:
#   netns_setup <tag>      creates ${NS_ROBOT}, ${NS_BACKEND}, veth ${VETH_R}/${VETH_B}; exports ROBOT_IP, BACKEND_IP
#   netns_cleanup          deletes them (installed as an EXIT trap by netns_setup)
#   in_robot CMD...        run CMD in the robot namespace; in_backend likewise
#   link_down / link_up    take the robot's end of the link down / up (a partition)
#   link_netem ARGS...     tc netem on both ends (e.g. "loss 10% delay 50ms"); link_netem_clear
set -euo pipefail

# Names and addresses of the two hosts (link devices named <dev prefix>r / <dev prefix>b); creates
# the namespaces and installs the cleanup trap.
_netns_hosts() {  # <tag> <device prefix letter>
  local tag="$1" dev="$2"
  [[ $(id -u) -eq 0 ]] || { echo "netns_lib: system tests need root (ip netns)" >&2; exit 77; }
  command -v ip >/dev/null || { echo "netns_lib: iproute2 missing" >&2; exit 1; }
  local n=$(( ($$ + RANDOM) % 200 + 20 ))
  NS_ROBOT="dvr${tag}${n}"
  NS_BACKEND="dvb${tag}${n}"
  VETH_R="${dev}r${tag}${n}"
  VETH_B="${dev}b${tag}${n}"
  local a=$(( 100 + n % 100 )) b=$(( n % 250 ))
  ROBOT_IP="10.${a}.${b}.1"
  BACKEND_IP="10.${a}.${b}.2"
  export NS_ROBOT NS_BACKEND VETH_R VETH_B ROBOT_IP BACKEND_IP
  trap netns_cleanup EXIT
  ip netns add "$NS_ROBOT"
  ip netns add "$NS_BACKEND"
}

netns_setup() {
  _netns_hosts "$1" v
  ip link add "$VETH_R" type veth peer name "$VETH_B"
  ip link set "$VETH_R" netns "$NS_ROBOT"
  ip link set "$VETH_B" netns "$NS_BACKEND"
  ip -n "$NS_ROBOT" addr add "$ROBOT_IP/24" dev "$VETH_R"
  ip -n "$NS_BACKEND" addr add "$BACKEND_IP/24" dev "$VETH_B"
  for ns in "$NS_ROBOT" "$NS_BACKEND"; do ip -n "$ns" link set lo up; done
  ip -n "$NS_ROBOT" link set "$VETH_R" up multicast on
  ip -n "$NS_BACKEND" link set "$VETH_B" up multicast on
  # Multicast discovery needs a route for 224.0.0.0/4 on the link (DESIGN.md "Facts verified").
  ip -n "$NS_ROBOT" route add 224.0.0.0/4 dev "$VETH_R"
  ip -n "$NS_BACKEND" route add 224.0.0.0/4 dev "$VETH_B"
  echo "[netns] robot $NS_ROBOT ($ROBOT_IP) <-> backend $NS_BACKEND ($BACKEND_IP)" >&2
}

netns_cleanup() {
  local ns
  if [[ -n "${LINKEM_PID:-}" ]]; then
    kill "$LINKEM_PID" 2>/dev/null || true
    wait "$LINKEM_PID" 2>/dev/null || true
    LINKEM_PID=""
    rm -f "${LINKEM_CONTROL:-}"
  fi
  for ns in "${NS_ROBOT:-}" "${NS_BACKEND:-}"; do
    [[ -n "$ns" ]] || continue
    # Kill whatever is left running inside, then delete the namespace (the veth goes with it).
    ip netns pids "$ns" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
    ip netns del "$ns" 2>/dev/null || true
  done
  # Shared-memory segments left by the processes we killed (only unused ones are removed).
  fastdds shm clean >/dev/null 2>&1 || true
}

in_robot() { ip netns exec "$NS_ROBOT" "$@"; }
in_backend() { ip netns exec "$NS_BACKEND" "$@"; }
link_down() { ip -n "$NS_ROBOT" link set "$VETH_R" down; }
link_up() {
  ip -n "$NS_ROBOT" link set "$VETH_R" up
  ip -n "$NS_ROBOT" route replace 224.0.0.0/4 dev "$VETH_R"
}
link_netem() {
  ip netns exec "$NS_ROBOT" tc qdisc replace dev "$VETH_R" root netem "$@"
  ip netns exec "$NS_BACKEND" tc qdisc replace dev "$VETH_B" root netem "$@"
}
link_netem_clear() {
  ip netns exec "$NS_ROBOT" tc qdisc del dev "$VETH_R" root 2>/dev/null || true
  ip netns exec "$NS_BACKEND" tc qdisc del dev "$VETH_B" root 2>/dev/null || true
}

# The same two hosts joined by a TUN device in each namespace and the user-space relay `linkem`
# (tests/linkem) instead of a veth pair, for tests that need loss and delay where the kernel has no
# sch_netem (tc netem). Same variables (VETH_R / VETH_B name the TUN devices, so link_down / link_up
# work unchanged); link_impair LOSS DELAY_MS changes the relay's impairment while it runs; the relay's
# packet counts are written to ${LINKEM_STATS} when netns_cleanup stops it.
netns_setup_tun() {
  [[ -c /dev/net/tun ]] || { echo "netns_lib: /dev/net/tun missing" >&2; exit 77; }
  local linkem="${DVSLAM_BINARY_DIR:?}/tests/linkem"
  [[ -x "$linkem" ]] || { echo "netns_lib: $linkem not built" >&2; exit 1; }
  LINKEM_CONTROL="$(mktemp -u /tmp/linkem.XXXXXX)"
  LINKEM_STATS="${LINKEM_CONTROL}.stats.json"
  export LINKEM_CONTROL LINKEM_STATS
  _netns_hosts "$1" t
  ip -n "$NS_ROBOT" tuntap add dev "$VETH_R" mode tun
  ip -n "$NS_BACKEND" tuntap add dev "$VETH_B" mode tun
  ip -n "$NS_ROBOT" addr add "$ROBOT_IP/24" dev "$VETH_R"
  ip -n "$NS_BACKEND" addr add "$BACKEND_IP/24" dev "$VETH_B"
  for ns in "$NS_ROBOT" "$NS_BACKEND"; do ip -n "$ns" link set lo up; done
  # A TUN device queues the packets the relay has not read yet (default 500). A reliable writer's
  # repair of a large backlog (DVSLAM_FAULTS_FRONTEND=robot: the replay of 15 s of feature frames to
  # a restarted estimator) is thousands of 1400-byte fragments, which overflow it whenever the relay
  # is not scheduled within the burst; DVSLAM_TUN_TXQUEUELEN=20000 removes those extra losses.
  # The default here is 2000 (~2.8 MB, a few image pairs): with the system saturated (two front-ends and
  # three estimators on 2 cores), 500 overflowed while the relay waited for a core, and the frames lost
  # that way are the test machine's, not the link's.
  local qlen="${DVSLAM_TUN_TXQUEUELEN:-2000}"
  ip -n "$NS_ROBOT" link set "$VETH_R" up multicast on txqueuelen "$qlen"
  ip -n "$NS_BACKEND" link set "$VETH_B" up multicast on txqueuelen "$qlen"
  ip -n "$NS_ROBOT" route add 224.0.0.0/4 dev "$VETH_R"
  ip -n "$NS_BACKEND" route add 224.0.0.0/4 dev "$VETH_B"
  mkfifo "$LINKEM_CONTROL"
  # The relay is the link: it runs ahead of the services it carries (nice -10), as a NIC would.
  nice -n -10 "$linkem" --ns-a "$NS_ROBOT" --dev-a "$VETH_R" --ns-b "$NS_BACKEND" --dev-b "$VETH_B" --control "$LINKEM_CONTROL" \
    --stats "$LINKEM_STATS" --seed "${DVSLAM_LINKEM_SEED:-7}" &
  LINKEM_PID=$!
  export LINKEM_PID
  echo "[netns] robot $NS_ROBOT ($ROBOT_IP) <-> backend $NS_BACKEND ($BACKEND_IP) through linkem (pid $LINKEM_PID)" >&2
}

link_impair() {  # <loss probability> <delay ms>
  echo "loss=$1 delay_ms=$2" > "$LINKEM_CONTROL"
}

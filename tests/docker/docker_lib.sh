#!/usr/bin/env bash
# The container tests (label docker) share one private Docker engine, started by docker.engine and
# stopped by docker.engine_stop (ctest fixture "docker"). Source this file, then:
#   engine_start   a network namespace of the test's (lo + a veth pair with 10.<a>.<b>.1/24 and a
#                  multicast route: a host with one LAN interface and nothing beyond it), dockerd in it
#                  with --bridge=none --iptables=false and private data/exec roots and socket (containers
#                  with network_mode: host share that namespace, never the machine's), debian:12 and
#                  debian:12-slim from debootstrap + docker import when the engine lacks them, and the
#                  dvslam image from this build (docker/build_from_host.sh); exit 77 when no engine
#                  can start here (not root, no dockerd, no base system).
#   engine_stop    removes every container, volume and image, stops the engine, deletes the namespace,
#                  the engine's folders and the state.
#   engine_attach  in each scenario: loads the state (exit 77 with the reason when the engine is not up).
#   dk ARGS...     /usr/bin/docker (the engine's own 20.10 client, not a newer one earlier in PATH) on the
#                  private socket; compose PROJECT FILE ARGS...: docker-compose -p PROJECT -f deploy/compose/FILE;
#                  in_ns CMD...: CMD in the engine's network namespace; probe ARGS...: tests/deploy_probe there.
# Environment: DVSLAM_DOCKER_STATE (state folder, set by tests/docker/CMakeLists.txt),
# DVSLAM_DOCKER_ROOTFS (a ready debootstrap folder instead of a new one, e.g. while developing),
# DVSLAM_DEBIAN_MIRROR (default http://deb.debian.org/debian), DVSLAM_DOCKER_IMAGE_TAR (an image saved
# with `docker save dvslam:latest`, e.g. one built from docker/Dockerfile, instead of the host build).
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BUILD="${DVSLAM_BINARY_DIR:?}"
STATE_DIR="${DVSLAM_DOCKER_STATE:-$BUILD/docker-test}"
STATE="$STATE_DIR/engine.env"
DOCKER_BIN=/usr/bin/docker
IMAGE=dvslam:latest

skip() { echo "SKIP: $*"; exit 77; }
dk() { "$DOCKER_BIN" -H "unix://$DK_SOCK" "$@"; }
in_ns() { ip netns exec "$DK_NS" "$@"; }
compose() {  # <project> <compose file in deploy/compose> args...
  local project="$1" file="$2"; shift 2
  DOCKER_HOST="unix://$DK_SOCK" DVSLAM_DOMAIN_ID="$DK_DOMAIN" docker-compose --ansi never -p "$project" \
    -f "$SRC/deploy/compose/$file" "$@"
}
probe() { in_ns env DVSLAM_DOMAIN_ID="$DK_DOMAIN" "$BUILD/tests/deploy_probe" "$@"; }
now_s() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }'; }

engine_attach() {
  [[ -f "$STATE" ]] || skip "no Docker engine (docker.engine did not start one: see its output)"
  # shellcheck disable=SC1090
  source "$STATE"
  [[ "${DK_STATUS:-}" == up ]] || skip "no Docker engine: ${DK_STATUS:-unknown}"
  kill -0 "$DK_DOCKERD_PID" 2>/dev/null || { echo "FAIL: the test engine (dockerd $DK_DOCKERD_PID) is gone"; exit 1; }
}

# Records why there is no engine for the scenarios, then skips.
engine_skip() {
  mkdir -p "$STATE_DIR"
  printf 'DK_STATUS=%q\n' "skipped: $*" > "$STATE"
  skip "$*"
}

# A DDS domain no other test holds: /tmp/dvslam-test-domain-<id>.lock (the lock files of
# tests/support unique_domain, which takes 100-199) held by a process that lives as long as the engine.
# The containers share the machine's IPC namespace (ipc: host), so shared memory is not separated by
# the network namespace: a domain of its own keeps them apart from other tests.
lock_domain() {
  local id
  for id in $(seq 200 231 | shuf); do
    exec 9>"/tmp/dvslam-test-domain-$id.lock"
    if flock -n 9; then
      setsid sleep 1000000 9>&9 < /dev/null > /dev/null 2>&1 &
      DK_LOCK_PID=$!
      exec 9>&-
      DK_DOMAIN=$id
      return 0
    fi
    exec 9>&-
  done
  echo "FAIL: no free DDS domain in 200-231"; exit 1
}

start_dockerd() {
  local n=$(( ($$ + RANDOM) % 200 + 20 ))
  DK_NS="dvdk$n"
  DK_IP="10.$(( 100 + n % 100 )).$(( n % 250 )).1"
  DK_ROOT="$(mktemp -d /tmp/dvslam-docker.XXXXXX)"
  DK_SOCK="$DK_ROOT/docker.sock"
  ip netns add "$DK_NS"
  ip -n "$DK_NS" link set lo up
  ip -n "$DK_NS" link add dvd0 type veth peer name dvd1
  ip -n "$DK_NS" addr add "$DK_IP/24" dev dvd0
  ip -n "$DK_NS" link set dvd0 up multicast on
  ip -n "$DK_NS" link set dvd1 up
  ip -n "$DK_NS" route add 224.0.0.0/4 dev dvd0
  echo '{}' > "$DK_ROOT/daemon.json"
  # nsenter (not ip netns exec, which remounts /sys and hides the cgroup hierarchy from dockerd);
  # setsid: the engine outlives this test (ctest fixture) and is stopped by docker.engine_stop.
  nsenter --net="/run/netns/$DK_NS" -- setsid dockerd --bridge=none --iptables=false --ip-masq=false --userland-proxy=false \
    --data-root "$DK_ROOT/data" --exec-root "$DK_ROOT/exec" -H "unix://$DK_SOCK" --pidfile "$DK_ROOT/dockerd.pid" \
    --config-file "$DK_ROOT/daemon.json" < /dev/null > "$DK_ROOT/dockerd.log" 2>&1 &
  DK_DOCKERD_PID=$!
  save_state starting
  local t
  for t in $(seq 1 120); do
    dk version --format '{{.Server.Version}}' > /dev/null 2>&1 && return 0
    kill -0 "$DK_DOCKERD_PID" 2>/dev/null || break
    sleep 0.5
  done
  tail -15 "$DK_ROOT/dockerd.log"
  engine_stop > /dev/null 2>&1 || true
  engine_skip "dockerd did not start (log above)"
}

save_state() {
  mkdir -p "$STATE_DIR"
  {
    printf 'DK_STATUS=%q\n' "$1"
    for v in DK_NS DK_IP DK_ROOT DK_SOCK DK_DOCKERD_PID DK_DOMAIN DK_LOCK_PID; do printf '%s=%q\n' "$v" "${!v:-}"; done
  } > "$STATE"
}

# debian:12 and debian:12-slim from one debootstrap --variant=minbase bookworm: the package lists, the
# downloaded packages and apt's caches removed; slim also without documentation, manual pages and
# translations, and dpkg told to leave them out (as Docker's official slim images do).
make_base_images() {
  local rootfs="${DVSLAM_DOCKER_ROOTFS:-}" t0
  t0="$(now_s)"
  if [[ -z "$rootfs" ]]; then
    command -v debootstrap > /dev/null || engine_skip "debootstrap missing (./dvslam deps installs it)"
    rootfs="$DK_ROOT/rootfs"
    echo "[docker] debootstrap --variant=minbase bookworm ($DK_ROOT/debootstrap.log)"
    if ! debootstrap --variant=minbase bookworm "$rootfs" "${DVSLAM_DEBIAN_MIRROR:-http://deb.debian.org/debian}" \
         > "$DK_ROOT/debootstrap.log" 2>&1; then
      tail -5 "$DK_ROOT/debootstrap.log"
      engine_skip "no Debian 12 base system: debootstrap failed (no mirror reachable?)"
    fi
  fi
  local x=(--exclude=./var/lib/apt/lists/* --exclude=./var/cache/apt/* --exclude=./var/cache/debconf/*-old --exclude=./dev/*)
  tar -C "$rootfs" "${x[@]}" -c . | dk import --change 'CMD ["bash"]' - debian:12 > /dev/null
  local slim="$DK_ROOT/slim-extra"
  mkdir -p "$slim/etc/dpkg/dpkg.cfg.d"
  printf '%s\n' 'path-exclude /usr/share/doc/*' 'path-include /usr/share/doc/*/copyright' 'path-exclude /usr/share/man/*' \
    'path-exclude /usr/share/info/*' 'path-exclude /usr/share/locale/*' 'path-include /usr/share/locale/locale.alias' \
    > "$slim/etc/dpkg/dpkg.cfg.d/docker-slim"
  tar -C "$rootfs" "${x[@]}" --exclude=./usr/share/doc/* --exclude=./usr/share/man/* --exclude=./usr/share/info/* \
      --exclude=./usr/share/locale/* -c . -C "$slim" ./etc/dpkg/dpkg.cfg.d/docker-slim |
    dk import --change 'CMD ["bash"]' - debian:12-slim > /dev/null
  echo "[docker] base images debian:12 ($(image_mb debian:12) MB) and debian:12-slim ($(image_mb debian:12-slim) MB) in $(since "$t0") s"
}

image_mb() { dk image inspect -f '{{.Size}}' "$1" | awk '{ printf "%.0f", $1 / 1e6 }'; }

build_image() {
  local t0
  t0="$(now_s)"
  if [[ -n "${DVSLAM_DOCKER_IMAGE_TAR:-}" ]]; then
    local loaded
    loaded="$(dk load -i "$DVSLAM_DOCKER_IMAGE_TAR" | sed -n 's/^Loaded image: //p' | head -1)"
    [[ -n "$loaded" ]] || { echo "FAIL: no tagged image in $DVSLAM_DOCKER_IMAGE_TAR"; exit 1; }
    [[ "$loaded" == "$IMAGE" ]] || dk tag "$loaded" "$IMAGE"
    echo "[docker] loaded $loaded from $DVSLAM_DOCKER_IMAGE_TAR as $IMAGE in $(since "$t0") s"
  else
    DOCKER="$DOCKER_BIN" DOCKER_HOST="unix://$DK_SOCK" "$SRC/docker/build_from_host.sh" "$BUILD" "$IMAGE" -q > /dev/null
    echo "[docker] built $IMAGE from this build (docker/Dockerfile.prebuilt) in $(since "$t0") s"
  fi
  echo "[docker] image $IMAGE: $(image_mb "$IMAGE") MB (base debian:12-slim $(image_mb debian:12-slim) MB)"
}

engine_start() {
  [[ $(id -u) -eq 0 ]] || engine_skip "the container tests need root (a network namespace and dockerd)"
  local c
  for c in dockerd "$DOCKER_BIN" docker-compose nsenter ip flock; do
    command -v "$c" > /dev/null || engine_skip "$c missing (./dvslam deps installs docker.io, docker-compose, iproute2)"
  done
  [[ -f "$STATE" ]] && engine_stop > /dev/null 2>&1 || true  # a previous run that was not stopped
  local t0
  t0="$(now_s)"
  lock_domain
  start_dockerd
  echo "[docker] engine $(dk version --format '{{.Server.Version}}') up in $(since "$t0") s: namespace $DK_NS ($DK_IP), $DK_ROOT, domain $DK_DOMAIN"
  if ! dk image inspect debian:12 > /dev/null 2>&1 || ! dk image inspect debian:12-slim > /dev/null 2>&1; then make_base_images; fi
  build_image
  save_state up
}

engine_stop() {
  [[ -f "$STATE" ]] || { echo "[docker] no engine state: nothing to stop"; return 0; }
  # shellcheck disable=SC1090
  source "$STATE"
  if [[ -n "${DK_SOCK:-}" ]] && dk version > /dev/null 2>&1; then
    local ids
    ids="$(dk ps -aq)"
    [[ -z "$ids" ]] || dk rm -f $ids > /dev/null 2>&1 || true
    dk volume prune -f > /dev/null 2>&1 || true
  fi
  if [[ -n "${DK_DOCKERD_PID:-}" ]] && kill -0 "$DK_DOCKERD_PID" 2>/dev/null; then
    kill "$DK_DOCKERD_PID"
    for _ in $(seq 1 60); do kill -0 "$DK_DOCKERD_PID" 2>/dev/null || break; sleep 0.5; done
    kill -9 "$DK_DOCKERD_PID" 2>/dev/null || true
  fi
  if [[ -n "${DK_NS:-}" ]]; then
    ip netns pids "$DK_NS" 2>/dev/null | xargs -r kill -9 2>/dev/null || true
    ip netns del "$DK_NS" 2>/dev/null || true
  fi
  [[ -n "${DK_LOCK_PID:-}" ]] && kill "$DK_LOCK_PID" 2>/dev/null || true
  if [[ -n "${DK_ROOT:-}" && -d "$DK_ROOT" ]]; then
    # The engine unmounts its layers when it stops; what a killed engine left mounted goes first.
    grep -o " $DK_ROOT/[^ ]*" /proc/mounts | sort -r | xargs -r -n1 umount -l 2>/dev/null || true
    rm -rf "$DK_ROOT"
  fi
  # Shared-memory segments of the killed participants (ipc: host); only unused ones are removed.
  fastdds shm clean > /dev/null 2>&1 || true
  rm -f "$STATE"
  echo "[docker] engine stopped; namespace, engine folders and state removed"
}

# Stops and removes a compose project's containers and volumes (trap of each scenario).
compose_down() {
  local project="$1" file="$2"
  compose "$project" "$file" down -v --remove-orphans -t 10 > /dev/null 2>&1 || true
}

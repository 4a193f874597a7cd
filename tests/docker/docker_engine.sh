#!/usr/bin/env bash
# docker.engine (ctest fixture setup) / docker.engine_stop (cleanup): the private engine of the
# container tests, the base images and the dvslam image from this build (tests/docker/docker_lib.sh).
#   docker_engine.sh start | stop
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
case "${1:-}" in
  start)
    engine_start
    # The image runs on its own: every program resolves its libraries, no security material is baked
    # in, and the programs answer --help.
    dk run --rm --network none "$IMAGE" /opt/dvslam/libexec/runtime_files.sh check
    if dk run --rm --network none "$IMAGE" ls /opt/dvslam/security > /dev/null 2>&1; then
      echo "FAIL: the image holds /opt/dvslam/security"; exit 1
    fi
    dk run --rm --network none "$IMAGE" sh -c 'for p in /opt/dvslam/bin/*; do $p --help > /dev/null || { echo "FAIL: $p --help"; exit 1; }; done'
    echo "PASS: engine up, image $IMAGE ready" ;;
  stop) engine_stop ;;
  *) echo "usage: docker_engine.sh start|stop"; exit 2 ;;
esac

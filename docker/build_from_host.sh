#!/usr/bin/env bash
# The runtime image from this host's build (Debian 12, ./dvslam build), without compiling in docker:
#   docker/build_from_host.sh [<build dir> [<tag> [<docker build args>...]]]   (defaults: build, dvslam:latest)
# Stages the programs and the libraries ldd lists (docker/runtime_files.sh collect) into a temporary
# build context and builds docker/Dockerfile.prebuilt from it (--network host: the runtime stage's RUN
# steps need no network, and an engine started with --bridge=none has no other). $DOCKER: the docker
# client (default: docker in PATH).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
build="${1:-$here/../build}"
tag="${2:-dvslam:latest}"
shift $(( $# < 2 ? $# : 2 ))
ctx="$(mktemp -d /tmp/dvslam-image-context.XXXXXX)"
trap 'rm -rf "$ctx"' EXIT
"$here/runtime_files.sh" collect "$build" "$ctx"
"${DOCKER:-docker}" build --network host -f "$here/Dockerfile.prebuilt" -t "$tag" "$@" "$ctx"

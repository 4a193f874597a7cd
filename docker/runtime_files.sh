#!/usr/bin/env bash
# The files of the runtime image, decided by `ldd` (not by a hand list of packages):
#   runtime_files.sh collect <build dir> <stage dir>
#       on Debian 12 where the programs were built (docker/Dockerfile's build stage, or this host for
#       docker/build_from_host.sh): writes a root file system overlay into <stage dir> —
#         /opt/dvslam/bin/        the service programs, dvslam-launch and dvslam-checkpoint (stripped)
#         /opt/dvslam/deploy/     deploy/ (qos.xml, deployments, service configs, compose files)
#         /opt/dvslam/build/share/vocabulary.pb   (deploy/config/place.yaml finds it there)
#         /opt/dvslam/libexec/runtime_files.sh    this script (prune and check run it in the image)
#         /usr/bin/fast-discovery-server          the Fast DDS Discovery Server (deploy/compose/backend.yml)
#         /usr/lib/x86_64-linux-gnu/<soname>      every shared library ldd lists for those programs
#   runtime_files.sh prune <stage dir>
#       in the base image (debian:12-slim): removes the staged libraries the base already has (same
#       file name in its library folders), then checks that every staged program resolves all its
#       libraries against the base plus the stage (exit 1 naming the missing ones).
#   runtime_files.sh check [<root>]
#       inside the image: every program's libraries resolve (ldd: no "not found").
set -euo pipefail

PROGRAMS=(dvslam-launch dvslam-camera-capture dvslam-odometry-bridge dvslam-feature-frontend dvslam-place-recognition
          dvslam-estimator dvslam-checkpoint)
EXTRA_PROGRAMS=(/usr/bin/fast-discovery-server)
LIBDIR=usr/lib/x86_64-linux-gnu
SELF="$(readlink -f "${BASH_SOURCE[0]}")"
die() { echo "runtime_files.sh: $*" >&2; exit 1; }

# Every library path ldd resolves for the given programs (one per line, unique); fails on "not found".
ldd_paths() {
  local out
  out="$(ldd "$@")" || die "ldd failed on $*"
  if grep -q "not found" <<<"$out"; then
    grep "not found" <<<"$out" >&2
    die "unresolved libraries (above)"
  fi
  awk '$2 == "=>" && $3 ~ /^\// { print $1 " " $3 }' <<<"$out" | sort -u
}

collect() {
  local build="$1" stage="$2" src
  src="$(cd "$(dirname "$SELF")/.." && pwd)"
  mkdir -p "$stage/opt/dvslam/bin" "$stage/opt/dvslam/build/share" "$stage/opt/dvslam/libexec" "$stage/$LIBDIR" "$stage/usr/bin"
  local p bins=()
  for p in "${PROGRAMS[@]}"; do
    [[ -x "$build/bin/$p" ]] || die "$build/bin/$p missing (./dvslam build)"
    cp "$build/bin/$p" "$stage/opt/dvslam/bin/$p"
    strip --strip-unneeded "$stage/opt/dvslam/bin/$p"
    bins+=("$build/bin/$p")
  done
  for p in "${EXTRA_PROGRAMS[@]}"; do
    [[ -x "$p" ]] || die "$p missing (Debian package fastdds-tools)"
    cp "$p" "$stage/$p"
    bins+=("$p")
  done
  [[ -f "$build/share/vocabulary.pb" ]] || die "$build/share/vocabulary.pb missing (built with the place tool)"
  cp "$build/share/vocabulary.pb" "$stage/opt/dvslam/build/share/"
  cp -r "$src/deploy" "$stage/opt/dvslam/deploy"
  cp "$SELF" "$stage/opt/dvslam/libexec/runtime_files.sh"
  local name path n=0
  while read -r name path; do
    cp -L "$path" "$stage/$LIBDIR/$name"
    n=$((n + 1))
  done < <(ldd_paths "${bins[@]}")
  echo "runtime_files.sh: staged ${#bins[@]} programs and $n libraries ($(du -sm "$stage" | cut -f1) MB) in $stage"
}

prune() {
  local stage="$1" f name kept=0 dropped=0
  for f in "$stage/$LIBDIR"/*; do
    name="$(basename "$f")"
    if [[ -e "/$LIBDIR/$name" || -e "/lib/x86_64-linux-gnu/$name" ]]; then
      rm -f "$f"
      dropped=$((dropped + 1))
    else
      kept=$((kept + 1))
    fi
  done
  echo "runtime_files.sh: $kept libraries added to the base, $dropped it already has ($(du -sm "$stage" | cut -f1) MB staged)"
  LD_LIBRARY_PATH="$stage/$LIBDIR" check "$stage"
}

check() {
  local root="${1:-}" p bins=()
  for p in "${PROGRAMS[@]}"; do bins+=("$root/opt/dvslam/bin/$p"); done
  for p in "${EXTRA_PROGRAMS[@]}"; do bins+=("$root$p"); done
  ldd_paths "${bins[@]}" > /dev/null
  echo "runtime_files.sh: every library of the ${#bins[@]} programs resolves"
}

case "${1:-}" in
  collect) [[ $# -eq 3 ]] || die "usage: runtime_files.sh collect <build dir> <stage dir>"; collect "$2" "$3" ;;
  prune) [[ $# -eq 2 ]] || die "usage: runtime_files.sh prune <stage dir>"; prune "$2" ;;
  check) check "${2:-}" ;;
  -h|--help) sed -n '2,/^set -euo/p' "$SELF" | sed '$d; s/^# \{0,1\}//' ;;
  *) die "usage: runtime_files.sh collect|prune|check ... (--help)" ;;
esac

#!/usr/bin/env bash
# Robot <-> backend link load (issue #8): bytes per second on the link, measured on the robot's veth
# (two network namespaces this script creates; root), once shipping images (front-end on the backend)
# and once shipping features (front-end on the robot). Writes $DVSLAM_OUT_DIR/bench/link.json.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SRC="$HERE/.."
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
BIN="$BUILD/bin"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
DURATION="${DVSLAM_BENCH_LINK_S:-30}"
mkdir -p "$OUT"
[[ $(id -u) -eq 0 ]] || { echo "bench_link: needs root (network namespaces); skipped" >&2; exit 0; }
source "$SRC/tests/system/netns_lib.sh"
netns_setup l
RUN="$(mktemp -d)"
trap 'netns_cleanup; rm -rf "$RUN"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_BENCH_DOMAIN:-212}"
tx_bytes() { ip -n "$NS_ROBOT" -s -j link show dev "$VETH_R" | python3 -c 'import json,sys; l=json.load(sys.stdin)[0]["stats64"]; print(l["tx"]["bytes"] + l["rx"]["bytes"])'; }

measure() {  # <label> <backend services> <frontend on robot: 0|1>
  local label="$1" only="$2" robot_frontend="$3"
  in_backend "$BIN/dvslam-launch" "$SRC/deploy/backend.yaml" --only "$only" --no-evaluator --duration $((DURATION + 10)) --out "$RUN/$label-b" \
    > "$RUN/$label-b.log" 2>&1 &
  local bpid=$!
  local fpid=""
  if [[ "$robot_frontend" == 1 ]]; then
    in_robot env DVSLAM_TRANSPORT_PROFILE=dvslam_udp "$BIN/dvslam-feature-frontend" --config "$SRC/deploy/config/frontend.yaml" \
      --name frontend > "$RUN/$label-f.log" 2>&1 &
    fpid=$!
  fi
  sleep 3
  local b0; b0=$(tx_bytes)
  in_robot "$BIN/dvslam-launch" "$SRC/deploy/robot.yaml" --duration "$DURATION" --out "$RUN/$label-r" > "$RUN/$label-r.log" 2>&1
  local b1; b1=$(tx_bytes)
  if [[ -n "$fpid" ]]; then ip netns pids "$NS_ROBOT" | xargs -r kill -INT 2>/dev/null || true; wait "$fpid" 2>/dev/null || true; fi
  wait "$bpid" || true
  echo "bench_link: $label: $(( (b1 - b0) / DURATION )) B/s; backend ran: $(grep -o '\[launcher\] [a-z-]* exited[^,]*' "$RUN/$label-b.log" | tr '\n' ' ')" >&2
  echo "bench_link: processes left in the backend namespace: $(ip netns pids "$NS_BACKEND" | xargs -r ps -o comm= -p | tr '\n' ' ')" >&2
  echo "$label $(( (b1 - b0) / DURATION ))" >> "$RUN/bytes.txt"
}
measure images estimator-ekf,frontend 0
measure features estimator-ekf 1
python3 - "$RUN" "$OUT/link.json" "$DURATION" <<'PY'
import json, sys, os
run, out, dur = sys.argv[1], sys.argv[2], int(sys.argv[3])
b = dict(l.split() for l in open(f"{run}/bytes.txt"))
res = {"seconds": dur, "bytes_per_s_images": int(b["images"]), "bytes_per_s_features": int(b["features"]),
       "ratio_images_to_features": int(b["images"]) / max(1, int(b["features"]))}
json.dump(res, open(out, "w"), indent=2)
print(json.dumps(res))
PY
echo "bench_link: wrote $OUT/link.json" >&2

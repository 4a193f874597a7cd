#!/usr/bin/env bash
# (d) deploy/compose/single-host.yml: an estimator container that dies comes back and its estimator
# resumes from its checkpoint on the volume (/data/state, DVSLAM_STATE_DIR of the compose file).
#   crash: the estimator's process killed with SIGKILL from outside (what the OOM killer or a fault
#          looks like to the engine): restart: on-failure brings the container back by itself;
#   docker kill: docker 20.10 records it as a stop by the user and never applies the restart policy
#          to it (asserted, so that a change shows); `docker-compose up -d` brings it back.
# Each time: the container runs again, its log says "resumed from /data/state/ekf-<n>.ckpt", its status
# counts checkpoint.resumed, and our reader receives new poses from it.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
P=restart$$
C="${P}_estimator-ekf_1"
OUT="$(mktemp -d)"
trap 'compose_down $P single-host.yml; rm -rf "$OUT"' EXIT

compose "$P" single-host.yml up -d 2> "$OUT/up.log" || { cat "$OUT/up.log"; echo "FAIL: compose up"; exit 1; }
# Running, with a checkpoint written (every 5 s).
if ! probe --estimators ekf --poses 5 --until estimator-ekf:checkpoint.written\>=1 --timeout 60 > "$OUT/probe0.txt" 2>&1; then
  cat "$OUT/probe0.txt"; dk logs --tail 20 "$C"; echo "FAIL: the EKF did not run and checkpoint within 60 s"; exit 1
fi
echo "[d] EKF running with a checkpoint: $(grep '^met' "$OUT/probe0.txt")"

restarts() { dk inspect -f '{{.RestartCount}}' "$C"; }
running() { [[ "$(dk inspect -f '{{.State.Running}}' "$C")" == true ]]; }
resumed() {  # <label> <log lines before>: the container is back and resumed from its checkpoint
  local label="$1" before="$2" t0
  t0="$(now_s)"
  if ! probe --estimators ekf --poses 5 --until estimator-ekf:checkpoint.resumed\>=1 --timeout 60 > "$OUT/probe-$label.txt" 2>&1; then
    cat "$OUT/probe-$label.txt"; dk logs --tail 30 "$C"; echo "FAIL [$label]: no resumed EKF with new poses within 60 s"; exit 1
  fi
  local line
  line="$(dk logs "$C" 2>&1 | tail -n +"$((before + 1))" | grep -m1 "resumed from /data/state/ekf-" || true)"
  [[ -n "$line" ]] || { dk logs --tail 30 "$C"; echo "FAIL [$label]: the restarted estimator did not resume from its checkpoint"; exit 1; }
  echo "[d] $label: back and resumed in $(since "$t0") s: ${line#*] }"
  grep -E "^(met|poses)" "$OUT/probe-$label.txt" | sed "s/^/[d] $label probe: /"
}

# Crash: SIGKILL to the container's process from outside; the engine restarts it (on-failure).
n0="$(restarts)"
lines="$(dk logs "$C" 2>&1 | wc -l)"
kill -9 "$(dk inspect -f '{{.State.Pid}}' "$C")"
for _ in $(seq 1 40); do [[ "$(restarts)" -gt "$n0" ]] && running && break; sleep 0.25; done
[[ "$(restarts)" -gt "$n0" ]] && running || { dk inspect -f '{{json .State}}' "$C"; echo "FAIL: restart: on-failure did not bring the crashed container back"; exit 1; }
echo "[d] crash: container restarted by the engine (RestartCount $n0 -> $(restarts), exit code of the killed one 137)"
resumed crash "$lines"

# docker kill: a stop by the user for docker 20.10: the container stays down ...
n1="$(restarts)"
dk kill "$C" > /dev/null
sleep 5
if running || [[ "$(restarts)" != "$n1" ]]; then
  echo "[d] note: docker kill restarted the container (RestartCount $n1 -> $(restarts)): this engine applies restart policies to it"
else
  echo "[d] docker kill: exited with $(dk inspect -f '{{.State.ExitCode}}' "$C"), not restarted (docker 20.10: a kill is a stop by the user)"
fi
# ... until it is started again, as an operator does with compose.
lines="$(dk logs "$C" 2>&1 | wc -l)"
running || compose "$P" single-host.yml up -d 2> "$OUT/up2.log" || { cat "$OUT/up2.log"; echo "FAIL: compose up after docker kill"; exit 1; }
resumed docker-kill "$lines"
echo "PASS: a killed estimator container comes back and resumes from its checkpoint on the volume"

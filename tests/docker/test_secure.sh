#!/usr/bin/env bash
# (c) deploy/compose/single-host-secure.yml (DDS Security) in the test engine, with material generated
# for this run (deploy/security/make_security.sh) and mounted read-only: poses of every estimator
# within 60 s, read outside the containers by a reader holding the evaluator's certificate; every
# container mounts the folder read-only (a write into it fails), and a reader without certificate on
# the same domain receives no pose in its first 15 s (while the certified one gets them). That the image
# holds no material is checked by docker.engine.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/docker_lib.sh"
engine_attach
P=secure$$
OUT="$(mktemp -d)"
export DVSLAM_SECURITY_HOST_DIR="$OUT/security"
trap 'compose_down $P single-host-secure.yml; rm -rf "$OUT"' EXIT
"$SRC/deploy/security/make_security.sh" "$DVSLAM_SECURITY_HOST_DIR" > "$OUT/make_security.log" 2>&1 || {
  cat "$OUT/make_security.log"; echo "FAIL: make_security.sh"; exit 1; }

t0="$(now_s)"
compose "$P" single-host-secure.yml up -d 2> "$OUT/up.log" || { cat "$OUT/up.log"; echo "FAIL: compose up"; exit 1; }
probe --profile dvslam_local --estimators ekf --poses 1 --timeout 15 > "$OUT/plain.txt" 2>&1 &
plain_pid=$!
fail=0
if probe --profile dvslam_local --security-dir "$DVSLAM_SECURITY_HOST_DIR" --identity evaluator --poses 5 --timeout 60 \
     > "$OUT/probe.txt" 2>&1; then
  grep -E "^(poses|summary)" "$OUT/probe.txt" | sed 's/^/[c] certified reader: /'
  echo "[c] poses of every estimator $(since "$t0") s after compose up"
else
  cat "$OUT/probe.txt"; echo "FAIL: the certified reader did not get 5 poses of every estimator within 60 s"; fail=1
fi
if wait "$plain_pid"; then echo "FAIL: a reader without certificate received poses: $(tail -1 "$OUT/plain.txt")"; fail=1
else echo "[c] reader without certificate: $(grep summary "$OUT/plain.txt")"; fi
for c in $(compose "$P" single-host-secure.yml ps -q); do
  name="$(dk inspect -f '{{.Name}}' "$c")"
  rw="$(dk inspect -f '{{range .Mounts}}{{if eq .Destination "/opt/dvslam/security"}}{{.RW}}{{end}}{{end}}' "$c")"
  [[ "$rw" == false ]] || { echo "FAIL: $name mounts /opt/dvslam/security with RW=$rw"; fail=1; }
done
if dk exec "${P}_estimator-ekf_1" sh -c 'echo x > /opt/dvslam/security/written-by-a-container' 2> "$OUT/write.txt"; then
  echo "FAIL: a container could write into the security material"; fail=1
else echo "[c] a write into the mounted material fails: $(head -1 "$OUT/write.txt")"; fi
if [[ $fail != 0 ]]; then
  for c in drivers estimator-ekf; do echo "--- $c"; dk logs --tail 15 "${P}_${c}_1" 2>&1; done
  exit 1
fi
echo "PASS: secure single-host compose with the material mounted read-only"

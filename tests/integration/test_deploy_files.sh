#!/usr/bin/env bash
# Every deployment artefact is valid without running it: each compose file passes Debian's
# `docker-compose config` and sets one transport for all its containers, each deployment file loads in
# dvslam-launch --check, each service config is accepted by its program (--print-config constructs the
# service: world, calibration, options), and the Dockerfile builds with exactly the steps ./dvslam runs.
# (The images are built and the compose files run by the container tests, tests/docker.)
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
fail=0
command -v docker-compose >/dev/null || { echo "FAIL: docker-compose missing (./dvslam deps installs it)"; exit 1; }
for f in "$SRC"/deploy/compose/*.yml; do
  if DVSLAM_BACKEND=192.0.2.1 docker-compose -f "$f" config -q; then echo "ok   compose $(basename "$f")"
  else echo "FAIL compose $f"; fail=1; fi
done
# A compose file that is wrong must fail (the check can fail).
bad="$(mktemp --suffix=.yml)"
printf 'services:\n  x:\n    image: dvslam\n    network_mode: host\n    ports: [oops\n' > "$bad"
if docker-compose -f "$bad" config -q 2>/dev/null; then echo "FAIL: a malformed compose file was accepted"; fail=1; fi
rm -f "$bad"
for f in "$SRC"/deploy/*.yaml; do
  if out="$("$BIN/dvslam-launch" "$f" --check 2>&1)"; then echo "ok   deployment $(basename "$f"): $(echo "$out" | head -1)"
  else echo "FAIL deployment $f: $out"; fail=1; fi
done
# The secure variants (deploy/secure): with freshly generated material every file checks (and names
# an identity per service); without the material --check refuses with the command that creates it.
sec="$(mktemp -d)"
"$SRC/deploy/security/make_security.sh" "$sec/security" 2>/dev/null || { echo "FAIL: make_security.sh"; fail=1; }
for f in "$SRC"/deploy/secure/*.yaml; do
  if out="$(DVSLAM_SECURITY_DIR="$sec/security" "$BIN/dvslam-launch" "$f" --check 2>&1)" && echo "$out" | head -1 | grep -q ", security $sec/security"; then
    echo "ok   secure deployment $(basename "$f"): $(echo "$out" | head -1)"
  else echo "FAIL secure deployment $f: $out"; fail=1; fi
  if out="$(DVSLAM_SECURITY_DIR="$sec/missing" "$BIN/dvslam-launch" "$f" --check 2>&1)" || ! echo "$out" | grep -q "make_security.sh"; then
    echo "FAIL: secure deployment $f without its material was accepted: $out"; fail=1
  fi
done
# Secure compose files: every container mounts the generated folder read-only and has the security
# environment, and each identity it names (or the launcher's secure deployment it runs) exists.
for f in "$SRC"/deploy/compose/*-secure.yml; do
  if out="$(DVSLAM_BACKEND=192.0.2.1 DVSLAM_SECURITY_HOST_DIR="$sec/security" docker-compose -f "$f" config |
             python3 "$SRC/tests/integration/check_secure_compose.py" "$sec/security" "$SRC" 2>&1)"; then
    echo "ok   secure compose $(basename "$f"): $out"
  else echo "FAIL secure compose $f: $out"; fail=1; fi
done
for f in "$SRC"/deploy/*.yaml; do
  [ "$(basename "$f")" = soak.yaml ] && continue  # the soak benchmark's fixture (bench/bench_soak.sh), not a user deployment
  [ -f "$SRC/deploy/secure/$(basename "$f")" ] || { echo "FAIL: no secure variant deploy/secure/$(basename "$f")"; fail=1; }
done
for f in "$SRC"/deploy/compose/*.yml; do
  case "$f" in *-secure.yml) continue ;; esac
  [ -f "${f%.yml}-secure.yml" ] || { echo "FAIL: no secure variant of compose $(basename "$f")"; fail=1; }
done
rm -rf "$sec"
program_of() {
  case "$(basename "$1")" in
    camera_*) echo dvslam-camera-capture ;;
    odometry_*) echo dvslam-odometry-bridge ;;
    frontend*) echo dvslam-feature-frontend ;;
    estimator_*) echo dvslam-estimator ;;
    place*) echo dvslam-place-recognition ;;
    *) echo "" ;;
  esac
}
for f in "$SRC"/deploy/config/*.yaml; do
  prog="$(program_of "$f")"
  [ -n "$prog" ] || { echo "FAIL: no program known for $f"; fail=1; continue; }
  if out="$(DVSLAM_DOMAIN_ID=${DVSLAM_TEST_DOMAIN:-231} "$BIN/$prog" --config "$f" --print-config 2>&1)"; then echo "ok   config $(basename "$f") ($prog)"
  else echo "FAIL config $f ($prog): $out" | head -5; fail=1; fi
done
# Transport of the compose files: every container sets the profile and the domain (the environment
# wins over the deployment file a launcher runs), one profile and discovery per file, and the split
# pairs agree with each other.
declare -A transport
for f in "$SRC"/deploy/compose/*.yml; do
  if out="$(DVSLAM_BACKEND=192.0.2.1 DVSLAM_SECURITY_HOST_DIR=/tmp docker-compose -f "$f" config |
             python3 "$SRC/tests/integration/check_compose_transport.py" "$(basename "$f")" 2>&1)"; then
    transport[$(basename "$f")]="$out"; echo "ok   compose transport $(basename "$f"): $out"
  else echo "FAIL compose transport: $out"; fail=1; fi
done
for pair in robot.yml:backend.yml robot-secure.yml:backend-secure.yml; do
  a="${pair%%:*}" b="${pair##*:}"
  [ "${transport[$a]:-}" = "${transport[$b]:-x}" ] || { echo "FAIL: $a (${transport[$a]:-}) and $b (${transport[$b]:-}) differ"; fail=1; }
done
# The image is built by the entry script's own steps, and its runtime stage holds what ldd lists
# (docker/runtime_files.sh), the same whether the programs were compiled in docker (docker/Dockerfile)
# or on the host (docker/Dockerfile.prebuilt, the container tests' image).
grep -q '^RUN ./dvslam deps' "$SRC/docker/Dockerfile" || { echo "FAIL: Dockerfile does not install with ./dvslam deps"; fail=1; }
grep -q './dvslam build' "$SRC/docker/Dockerfile" || { echo "FAIL: Dockerfile does not build with ./dvslam build"; fail=1; }
grep -q 'runtime_files.sh collect build /stage' "$SRC/docker/Dockerfile" || { echo "FAIL: Dockerfile does not stage the runtime with docker/runtime_files.sh"; fail=1; }
runtime_stage() { sed -n '/^# ---- runtime stage/,$p' "$1" | tail -n +2; }
if [ -z "$(runtime_stage "$SRC/docker/Dockerfile")" ] || ! diff <(runtime_stage "$SRC/docker/Dockerfile") <(runtime_stage "$SRC/docker/Dockerfile.prebuilt"); then
  echo "FAIL: the runtime stages of docker/Dockerfile and docker/Dockerfile.prebuilt differ"; fail=1
fi
if grep -q '^RUN.*apt-get' <(runtime_stage "$SRC/docker/Dockerfile"); then echo "FAIL: the runtime stage installs packages"; fail=1; fi
[ "$fail" = 0 ] && echo "PASS: compose files, deployments, service configs and Dockerfile are valid"
exit "$fail"

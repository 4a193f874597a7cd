#!/usr/bin/env bash
# Runs every benchmark script bench/bench_*.sh in name order; each writes JSON under $DVSLAM_OUT_DIR/bench.
# A failing benchmark is reported and the others still run; the exit code is non-zero if any failed.
set -uo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
export DVSLAM_BUILD_DIR="${DVSLAM_BUILD_DIR:-$HERE/../build}"
export DVSLAM_OUT_DIR="${DVSLAM_OUT_DIR:-$HERE/../out}"
mkdir -p "$DVSLAM_OUT_DIR/bench"
failed=()
for script in "$HERE"/bench_*.sh; do
  [[ -e "$script" ]] || continue
  name="$(basename "$script" .sh)"
  echo "[bench] ${name} ..." >&2
  start=$(date +%s)
  if bash "$script"; then
    echo "[bench] ${name} done in $(( $(date +%s) - start )) s" >&2
  else
    echo "[bench] ${name} FAILED" >&2
    failed+=("$name")
  fi
done
echo "[bench] results:" >&2
ls -1 "$DVSLAM_OUT_DIR/bench" >&2
if [[ ${#failed[@]} -gt 0 ]]; then echo "[bench] failed: ${failed[*]}" >&2; exit 1; fi

#!/usr/bin/env bash
# Coverage-guided fuzzing of every decoder with libFuzzer (tests/fuzz): builds the fuzz_<target> binaries
# with clang + AddressSanitizer in a separate build dir, runs each for a bounded time from the committed
# seed corpus (tests/fuzz/corpus/<target>/, copied: the repository is not written) and writes
# $DVSLAM_OUT_DIR/bench/fuzz.json (executions, exec/s, crashes, corpus growth, peak RSS per target).
# Crash inputs are kept under $DVSLAM_OUT_DIR/bench/fuzz_artifacts/.
#   DVSLAM_FUZZ_SECONDS   per-target time budget (default 60)
#   DVSLAM_FUZZ_TARGETS   space-separated subset (default: all)
#   DVSLAM_FUZZ_BUILD_DIR clang build dir (default <repo>/build-fuzz)
#   DVSLAM_SKIP_FUZZ=1    skip (e.g. in ./dvslam bench on a machine without time for a clang build)
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$HERE/.."
OUT_DIR="${DVSLAM_OUT_DIR:-$ROOT/out}"
FUZZ_BUILD="${DVSLAM_FUZZ_BUILD_DIR:-$ROOT/build-fuzz}"
SECONDS_PER_TARGET="${DVSLAM_FUZZ_SECONDS:-60}"
TARGETS="${DVSLAM_FUZZ_TARGETS:-wire config persist_file checkpoint place datasets place_store}"
JOBS="${DVSLAM_JOBS:-2}"
if [[ "${DVSLAM_SKIP_FUZZ:-0}" == 1 ]]; then echo "bench_fuzz: skipped (DVSLAM_SKIP_FUZZ=1)" >&2; exit 0; fi
command -v clang++ >/dev/null || { echo "bench_fuzz: clang++ not found (./dvslam deps installs clang and libfuzzer-14-dev)" >&2; exit 1; }
mkdir -p "$OUT_DIR/bench"

if [[ ! -f "$FUZZ_BUILD/CMakeCache.txt" ]]; then
  echo "bench_fuzz: configuring $FUZZ_BUILD (clang, ASan, libFuzzer)" >&2
  CC=clang CXX=clang++ cmake -S "$ROOT" -B "$FUZZ_BUILD" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DDVSLAM_BUILD_FUZZERS=ON -DDVSLAM_SANITIZER=address -DDVSLAM_BUILD_BENCHMARKS=OFF >/dev/null
fi
bins=()
for t in $TARGETS; do bins+=("fuzz_$t"); done
echo "bench_fuzz: building ${bins[*]} (-j$JOBS)" >&2
cmake --build "$FUZZ_BUILD" -j"$JOBS" --target "${bins[@]}" >&2

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
art="$OUT_DIR/bench/fuzz_artifacts"
mkdir -p "$art"
for t in $TARGETS; do
  seeds="$ROOT/tests/fuzz/corpus/$t"
  mkdir -p "$tmp/corpus_$t"
  cp "$seeds"/* "$tmp/corpus_$t/"
  n0=$(ls "$tmp/corpus_$t" | wc -l)
  echo "bench_fuzz: fuzz_$t for ${SECONDS_PER_TARGET}s from $n0 seeds" >&2
  set +e
  ASAN_OPTIONS=detect_leaks=0:abort_on_error=0 "$FUZZ_BUILD/bin/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" \
    -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 -artifact_prefix="$art/$t-" \
    "$tmp/corpus_$t" >"$tmp/$t.log" 2>&1
  rc=$?
  set -e
  echo "$rc" >"$tmp/$t.rc"
  echo "$n0" >"$tmp/$t.n0"
  ls "$tmp/corpus_$t" | wc -l >"$tmp/$t.n1"
  tail -n 3 "$tmp/$t.log" | sed "s/^/  [fuzz_$t] /" >&2
done

python3 - "$tmp" "$OUT_DIR/bench/fuzz.json" "$SECONDS_PER_TARGET" "$art" $TARGETS <<'PY'
import json, os, re, sys
tmp, out, secs, art, targets = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5:]
rows = []
for t in targets:
    log = open(os.path.join(tmp, t + ".log"), errors="replace").read()
    stat = lambda k: int(m.group(1)) if (m := re.search(r"stat::%s:\s*(\d+)" % k, log)) else None
    cov = re.findall(r"cov: (\d+) ft: (\d+)", log)
    rc = int(open(os.path.join(tmp, t + ".rc")).read())
    artifacts = sorted(f for f in os.listdir(art) if f.startswith(t + "-"))
    crashed = rc != 0 or bool(re.search(r"==ERROR|deadly signal|uncaught exception", log))
    first = re.search(r"(==\d+==ERROR: .*|.*deadly signal.*|.*uncaught exception.*|terminate called.*)", log)
    rows.append({"target": t, "seconds": secs, "executions": stat("number_of_executed_units"),
                 "exec_per_second": stat("average_exec_per_sec"), "peak_rss_mb": stat("peak_rss_mb"),
                 "new_units_added": stat("new_units_added"),
                 "coverage_edges": int(cov[-1][0]) if cov else None, "features": int(cov[-1][1]) if cov else None,
                 "corpus_start": int(open(os.path.join(tmp, t + ".n0")).read()),
                 "corpus_end": int(open(os.path.join(tmp, t + ".n1")).read()),
                 "crashes": 1 if crashed else 0, "exit_code": rc,
                 "first_error": first.group(1).strip() if (crashed and first) else None,
                 "artifacts": [os.path.join(art, a) for a in artifacts]})
json.dump({"benchmark": "fuzz", "engine": "libFuzzer (clang, -fsanitize=fuzzer,address)",
           "seconds_per_target": secs, "results": rows,
           "total_executions": sum(r["executions"] or 0 for r in rows),
           "total_crashes": sum(r["crashes"] for r in rows)}, open(out, "w"), indent=2)
for r in rows:
    print(f"[bench] fuzz_{r['target']:13s} {r['executions'] or 0:>10} execs {r['exec_per_second'] or 0:>7}/s "
          f"cov {r['coverage_edges']} corpus {r['corpus_start']}->{r['corpus_end']} crashes {r['crashes']}", file=sys.stderr)
PY

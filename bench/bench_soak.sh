#!/usr/bin/env bash
# Soak benchmark (issue #9): the local deployment's services (deploy/soak.yaml = deploy/local.yaml with
# sources that run 12 laps) under dvslam-launch for $DVSLAM_SOAK_S seconds (default 600), sampling the
# resident set (VmRSS, /proc/<pid>/status) of every service and of the launcher every
# $DVSLAM_SOAK_PERIOD_S seconds (default 5). bench/soak_report.py turns the samples into soak.json: per
# process RSS at the end of the warm-up ($DVSLAM_SOAK_WARMUP_S, default 120 s), at half time, at the end,
# the maximum, growth % (medians over $DVSLAM_SOAK_WINDOW_S = 60 s windows) and a Theil-Sen trend, pass/fail
# against $DVSLAM_SOAK_BOUND_PCT (5 %); for the place database its keyframes (revisits are skipped) and
# bytes per keyframe; plus the run's RMSE / latency from the launcher's summary.json. Writes
# $DVSLAM_OUT_DIR/bench/soak.json, soak_samples.csv, soak_summary.json and soak_logs/; exits 0 even if the bound is
# missed (the JSON says pass/fail), non-zero only if the run itself failed.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
BUILD="${DVSLAM_BUILD_DIR:-$HERE/../build}"
OUT="${DVSLAM_OUT_DIR:-$HERE/../out}/bench"
SOAK_S="${DVSLAM_SOAK_S:-600}"
PERIOD_S="${DVSLAM_SOAK_PERIOD_S:-5}"
WARMUP_S="${DVSLAM_SOAK_WARMUP_S:-$(( SOAK_S >= 600 ? 120 : SOAK_S / 5 ))}"
BOUND_PCT="${DVSLAM_SOAK_BOUND_PCT:-5}"
if (( SOAK_S > 900 )); then echo "bench_soak: DVSLAM_SOAK_S=$SOAK_S exceeds the soak route (12 laps, ~930 s)" >&2; exit 2; fi
mkdir -p "$OUT"
RUN="$(mktemp -d)"
LAUNCH_PID=""
trap '[[ -n "$LAUNCH_PID" ]] && kill "$LAUNCH_PID" 2>/dev/null; rm -rf "$RUN"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_BENCH_DOMAIN:-212}"
echo "bench_soak: deploy/soak.yaml for ${SOAK_S} s (warm-up ${WARMUP_S} s, a sample every ${PERIOD_S} s) ..." >&2
"$BUILD/bin/dvslam-launch" "$HERE/../deploy/soak.yaml" --duration "$SOAK_S" --timeout $((SOAK_S + 120)) \
  --out "$RUN/soak" > "$RUN/launch.log" 2>&1 &
LAUNCH_PID=$!

# Sampler: the launcher and its children (named by their --name argument), every PERIOD_S seconds.
python3 - "$LAUNCH_PID" "$PERIOD_S" "$RUN/samples.csv" "$RUN/soak/logs/place.log" <<'PY' &
import os, re, sys, time
launcher, period, out, place_log = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4]
def rss_kb(pid):
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"): return int(line.split()[1])
    except OSError: return None
    return None
def children(ppid):
    kids = {}
    for d in os.listdir("/proc"):
        if not d.isdigit(): continue
        try:
            stat = open(f"/proc/{d}/stat").read()
            if int(stat[stat.rindex(")") + 2:].split()[1]) != ppid: continue
            argv = open(f"/proc/{d}/cmdline").read().split("\0")
        except (OSError, ValueError): continue
        name = argv[argv.index("--name") + 1] if "--name" in argv[:-1] else os.path.basename(argv[0])
        kids[name] = int(d)
    return kids
kf_re = re.compile(r"database: (\d+) keyframes, ([0-9.]+) MB in memory")
def keyframes():  # the place service's latest "database: N keyframes, M MB in memory" line
    try:
        last = (None, None)
        for line in open(place_log, errors="replace"):
            m = kf_re.search(line)
            if m: last = (int(m.group(1)), float(m.group(2)))
        return last
    except OSError: return (None, None)
t0 = time.monotonic()
with open(out, "w") as f:
    f.write("t_s,process,pid,rss_kb,place_keyframes,place_db_mb\n")
    while rss_kb(launcher) is not None:
        t = time.monotonic() - t0
        kf, db_mb = keyframes()
        procs = {"launcher": launcher, **children(launcher)}
        for name, pid in sorted(procs.items()):
            r = rss_kb(pid)
            if r is not None: f.write(f"{t:.1f},{name},{pid},{r},{'' if kf is None else kf},{'' if db_mb is None else db_mb}\n")
        f.flush()
        time.sleep(period)
PY
SAMPLER=$!
rc=0
wait "$LAUNCH_PID" || rc=$?
LAUNCH_PID=""
wait "$SAMPLER" || true
cp "$RUN/samples.csv" "$OUT/soak_samples.csv"
if [[ $rc -ne 0 ]]; then tail -30 "$RUN/launch.log" >&2; echo "bench_soak: dvslam-launch exited with $rc" >&2; fi

cp "$RUN/soak/summary.json" "$OUT/soak_summary.json" 2>/dev/null || true
rm -rf "$OUT/soak_logs"; cp -r "$RUN/soak/logs" "$OUT/soak_logs" 2>/dev/null || true  # the services' logs (map sizes at shutdown, ...)
cp "$RUN"/soak/poses_*.csv "$OUT/soak_logs/" 2>/dev/null || true  # per pose: stamp, reception and capture wall times
python3 "$HERE/soak_report.py" "$RUN/samples.csv" "$RUN/soak/summary.json" "$RUN/soak/state/place" "$OUT/soak.json" \
  "$SOAK_S" "$WARMUP_S" "$BOUND_PCT" "$rc" "${DVSLAM_SOAK_WINDOW_S:-60}"
echo "bench_soak: wrote $OUT/soak.json" >&2
exit "$rc"

#!/usr/bin/env bash
# Soak benchmark (issue #9): the local deployment's services (deploy/soak.yaml = deploy/local.yaml with
# sources that run 12 laps) under dvslam-launch for $DVSLAM_SOAK_S seconds (default 600), sampling the
# resident set (VmRSS, /proc/<pid>/status) of every service and of the launcher every
# $DVSLAM_SOAK_PERIOD_S seconds (default 5). Per process: RSS at the end of the warm-up
# ($DVSLAM_SOAK_WARMUP_S, default 120 s; median of the samples in the 15 s after it), at the end (median
# of the last 15 s of the run, before the shutdown), the maximum, growth % and pass/fail against 5 %.
# The place database grows with its keyframes by design: for it the JSON also gives the growth per
# keyframe, the on-disk bytes per keyframe (snapshot size / keyframes) and the growth left after
# subtracting the keyframes' database bytes. Plus the run's RMSE / latency from summary.json.
# Writes $DVSLAM_OUT_DIR/bench/soak.json (and soak_samples.csv); exit 0 even if the bound is missed (a
# benchmark reports: the JSON says pass/fail), non-zero only if the run itself failed.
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
"$BUILD/bin/dvslam-launch" "$HERE/../deploy/soak.yaml" --duration "$SOAK_S" --timeout $((SOAK_S + 120)) --fresh \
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
kf_re = re.compile(r"database: (\d+) keyframes")
def keyframes():
    try:
        last = None
        for line in open(place_log, errors="replace"):
            m = kf_re.search(line)
            if m: last = int(m.group(1))
        return last
    except OSError: return None
t0 = time.monotonic()
with open(out, "w") as f:
    f.write("t_s,process,pid,rss_kb,place_keyframes\n")
    while rss_kb(launcher) is not None:
        t = time.monotonic() - t0
        kf = keyframes()
        procs = {"launcher": launcher, **children(launcher)}
        for name, pid in sorted(procs.items()):
            r = rss_kb(pid)
            if r is not None: f.write(f"{t:.1f},{name},{pid},{r},{'' if kf is None else kf}\n")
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

python3 - "$RUN" "$OUT/soak.json" "$SOAK_S" "$WARMUP_S" "$BOUND_PCT" "$rc" <<'PY'
import csv, glob, json, os, statistics, sys
run, out, soak_s, warmup_s, bound, rc = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6])
rows = list(csv.DictReader(open(f"{run}/samples.csv")))
by = {}
for r in rows: by.setdefault(r["process"], []).append(r)
# The run proper ends when the launcher starts stopping the services (shutdown snapshots etc. after it).
end_t = soak_s - 3  # the sampler's clock starts a little after the launcher's: stay clear of the stop
win = 15.0
def median_mb(samples, lo, hi):
    v = [int(s["rss_kb"]) / 1024 for s in samples if lo <= float(s["t_s"]) <= hi]
    return statistics.median(v) if v else None
def kf_at(samples, lo, hi):
    v = [int(s["place_keyframes"]) for s in samples if lo <= float(s["t_s"]) <= hi and s["place_keyframes"]]
    return statistics.median(v) if v else None
summary = {}
try: summary = json.load(open(f"{run}/soak/summary.json"))
except OSError: pass
status = summary.get("status", {})
snap = sorted(glob.glob(f"{run}/soak/state/place/place-*.snapshot"))
procs = {}
for name, samples in sorted(by.items()):
    inrun = [s for s in samples if float(s["t_s"]) <= end_t]
    warm = median_mb(inrun, warmup_s, warmup_s + win)
    end = median_mb(inrun, end_t - win, end_t)
    mx = max((int(s["rss_kb"]) / 1024 for s in samples), default=None)
    mx_run = max((int(s["rss_kb"]) / 1024 for s in inrun), default=None)
    growth = (end - warm) / warm * 100 if warm and end else None
    pids = sorted({s["pid"] for s in samples})
    p = {"rss_mb_warmup": warm, "rss_mb_end": end, "rss_mb_max_run": mx_run, "rss_mb_max_incl_shutdown": mx,
         "growth_pct": growth, "pass": growth is not None and growth < bound, "pids": len(pids), "samples": len(samples)}
    if name == "place" and growth is not None:
        k0 = kf_at(by.get("launcher", samples), warmup_s, warmup_s + win)
        k1 = kf_at(by.get("launcher", samples), end_t - win, end_t)
        final_kf = status.get("place", {}).get("counters", {}).get("keyframes")
        p["keyframes_warmup"], p["keyframes_end"], p["keyframes_final"] = k0, k1, final_kf
        if k0 is not None and k1 is not None and k1 > k0:
            per_kf = (end - warm) / (k1 - k0)
            p["growth_mb_per_keyframe"] = per_kf
            if snap and final_kf:
                # the database's own bytes per keyframe: the snapshot holds exactly the keyframes' data
                newest = snap[-1]
                disk_kf = os.path.getsize(newest) / max(final_kf, 1)
                p["database_bytes_per_keyframe_on_disk"] = disk_kf
                resid = (end - warm) - (k1 - k0) * disk_kf / 2**20
                p["growth_excluding_database_mb"] = resid
                p["growth_excluding_database_pct"] = resid / warm * 100
                p["pass_excluding_database"] = resid / warm * 100 < bound
        p["note"] = ("the keyframe database grows by design (every keyframe's features are kept for "
                     "verification); growth_excluding_database_pct subtracts the keyframes' snapshot bytes")
    if name.startswith("estimator"):
        p["note"] = "the map grows: active landmarks up to the filter's window, archived landmarks are kept"
    procs[name] = p
est = [{k: e.get(k) for k in ("filter", "poses", "landmarks", "rmse_position", "final_error_m", "latency_ms_p50", "latency_ms_p99")}
       for e in summary.get("estimators", [])]
res = {"deployment": "soak", "seconds": soak_s, "warmup_s": warmup_s, "window_s": win, "bound_pct": bound,
       "launcher_exit_code": rc, "all_pass": all(p["pass"] for p in procs.values()) and rc == 0,
       "processes": procs, "estimators": est,
       "frames_published": summary.get("frames_published"), "frames_processed": summary.get("frames_processed"),
       "latency_ms_p50": summary.get("latency_ms_p50"), "latency_ms_p99": summary.get("latency_ms_p99"),
       "services": summary.get("services"), "status": status}
json.dump(res, open(out, "w"), indent=2)
for n, p in procs.items():
    g = p["growth_pct"]
    extra = f"  ({p['growth_mb_per_keyframe']:.3f} MB/keyframe; excl. database {p['growth_excluding_database_pct']:+.1f} %)" if "growth_excluding_database_pct" in p else ""
    print(f"  {n:16s} warm-up {p['rss_mb_warmup'] or 0:7.1f} MB  end {p['rss_mb_end'] or 0:7.1f} MB  max {p['rss_mb_max_run'] or 0:7.1f} MB  "
          f"growth {g if g is not None else float('nan'):+6.1f} %  {'pass' if p['pass'] else 'FAIL'}{extra}", file=sys.stderr)
for e in est:
    print(f"  {e['filter']:6s} rmse {e['rmse_position']} m  latency p50 {e['latency_ms_p50']} ms  landmarks {e['landmarks']}", file=sys.stderr)
PY
echo "bench_soak: wrote $OUT/soak.json" >&2
exit "$rc"

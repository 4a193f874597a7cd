#!/usr/bin/env python3
"""The soak benchmark's report (bench/bench_soak.sh): RSS samples + the launcher's summary.json -> soak.json.

usage: soak_report.py <samples.csv> <summary.json|-> <place state dir|-> <out.json> <seconds> <warmup s> <bound %> <launcher rc> [window s]

Per process: RSS at the end of the warm-up (median of the samples in the `window` s — default 60 — after
it), at the end (median of the last `window` s before the launcher stops the services), the maximum,
growth % = (end - warm-up) / warm-up and pass/fail against the bound. Medians over windows of a dozen
samples, not single samples: a service's RSS moves by a few MB with transient work (a backlog of frames
after a CPU stall, a SEIF recovery, a checkpoint being serialized) that is no growth. As a second,
independent view of a trend: the Theil–Sen slope (median of the pairwise slopes) over every sample after
the warm-up, as MB/min and as the growth it projects over the measured span (growth_pct_trend); a process
passes only if both are below the bound. Also the growth over the second half of the run. For the place
service: keyframes and the database's own heap bytes (PlaceDatabase::memory_bytes, from its log) at the
window ends, the growth per keyframe added, revisit keyframes skipped, and the state folder's bytes.
"""
import csv
import glob
import json
import os
import statistics
import sys

samples_csv, summary_json, state_dir, out = sys.argv[1:5]
soak_s, warmup_s, bound, rc = float(sys.argv[5]), float(sys.argv[6]), float(sys.argv[7]), int(sys.argv[8])
WIN = float(sys.argv[9]) if len(sys.argv) > 9 else 60.0
end_t = soak_s - 3  # the sampler's clock starts a little after the launcher's: stay clear of the stop
half_t = soak_s / 2

rows = list(csv.DictReader(open(samples_csv)))
by = {}
for r in rows:
    by.setdefault(r["process"], []).append(r)


def median_mb(samples, lo, hi):
    v = [int(s["rss_kb"]) / 1024 for s in samples if lo <= float(s["t_s"]) <= hi]
    return statistics.median(v) if v else None


def kf_at(lo, hi, col="place_keyframes", conv=int):
    v = [conv(s[col]) for s in rows if lo <= float(s["t_s"]) <= hi and s.get(col)]
    return statistics.median(v) if v else None


def pct(a, b):
    return (b - a) / a * 100 if a and b else None


def theil_sen(samples, lo, hi):
    """Median pairwise slope (MB/s) of RSS over [lo, hi]; pairs closer than 30 s apart are skipped (noise)."""
    pts = [(float(s["t_s"]), int(s["rss_kb"]) / 1024) for s in samples if lo <= float(s["t_s"]) <= hi]
    slopes = [(b[1] - a[1]) / (b[0] - a[0]) for i, a in enumerate(pts) for b in pts[i + 1:] if b[0] - a[0] >= 30]
    return statistics.median(slopes) if slopes else None


summary = {}
if summary_json != "-" and os.path.exists(summary_json):
    summary = json.load(open(summary_json))
status = summary.get("status", {})
state_bytes = None
if state_dir != "-" and os.path.isdir(state_dir):
    files = glob.glob(os.path.join(state_dir, "place-*.snapshot")) + glob.glob(os.path.join(state_dir, "place-*.journal"))
    state_bytes = {os.path.basename(f): os.path.getsize(f) for f in files}

procs = {}
for name, samples in sorted(by.items()):
    inrun = [s for s in samples if float(s["t_s"]) <= end_t]
    warm = median_mb(inrun, warmup_s, warmup_s + WIN)
    half = median_mb(inrun, half_t, half_t + WIN)
    end = median_mb(inrun, end_t - WIN, end_t)
    growth = pct(warm, end)
    slope = theil_sen(inrun, warmup_s, end_t)
    span = end_t - warmup_s
    trend = slope * span / warm * 100 if slope is not None and warm else None
    p = {"rss_mb_warmup": warm, "rss_mb_half": half, "rss_mb_end": end,
         "trend_mb_per_min": slope * 60 if slope is not None else None, "growth_pct_trend": trend,
         "rss_mb_max_run": max((int(s["rss_kb"]) / 1024 for s in inrun), default=None),
         "rss_mb_max_incl_shutdown": max((int(s["rss_kb"]) / 1024 for s in samples), default=None),
         "growth_pct": growth, "growth_pct_second_half": pct(half, end),
         "pass": growth is not None and growth < bound and trend is not None and trend < bound, "pids": len({s["pid"] for s in samples}), "samples": len(samples)}
    if name == "place":
        k0, kh, k1 = kf_at(warmup_s, warmup_s + WIN), kf_at(half_t, half_t + WIN), kf_at(end_t - WIN, end_t)
        pc = status.get("place", {}).get("counters", {})
        final_kf = pc.get("keyframes")
        p.update({"keyframes_warmup": k0, "keyframes_half": kh, "keyframes_end": k1, "keyframes_final": final_kf,
                  "keyframes_skipped_revisit": pc.get("keyframes.skipped_revisit", 0)})
        if k0 is not None and k1 is not None and k1 > k0 and growth is not None:
            p["growth_mb_per_keyframe"] = (end - warm) / (k1 - k0)
            m0, m1 = kf_at(warmup_s, warmup_s + WIN, "place_db_mb", float), kf_at(end_t - WIN, end_t, "place_db_mb", float)
            if m0 is not None and m1 is not None:
                # the database's own heap bytes (PlaceDatabase::memory_bytes, logged every 50 keyframes)
                resid = (end - warm) - (m1 - m0)
                p.update({"database_mb_warmup": m0, "database_mb_end": m1,
                          "database_mb_per_keyframe": (m1 - m0) / (k1 - k0),
                          "growth_excluding_database_mb": resid, "growth_excluding_database_pct": resid / warm * 100,
                          "pass_excluding_database": resid / warm * 100 < bound})
            if state_bytes and final_kf:
                # on disk: the newest snapshot + its journal hold every keyframe once (older ones are the fallback)
                snaps = sorted(f for f in state_bytes if f.endswith(".snapshot"))
                newest = snaps[-1] if snaps else None
                jr = newest.replace(".snapshot", ".journal") if newest else None
                db_bytes = (state_bytes.get(newest, 0) + state_bytes.get(jr, 0)) if newest else None
                if db_bytes:
                    p.update({"disk_bytes_per_keyframe": db_bytes / final_kf, "state_files_bytes": state_bytes})
        p["note"] = ("a keyframe candidate at a place the database already holds is skipped (skip_revisit_keyframes): "
                     "the database grows with the area covered; growth_excluding_database_pct is informative only")
    if name.startswith("estimator"):
        p["note"] = ("EKF/SVSF/ASVSF: active window + archive, duplicates fused on archiving (merge_radius_m); "
                     "SEIF likewise with archiving (deploy/config/estimator_seif.yaml: marginalized out of its information form)")
    if name == "launcher":
        p["note"] = "the evaluator keeps 64 bytes per pose (stamp, x, y, theta, variances, reception time)"
    procs[name] = p

est = [{k: e.get(k) for k in ("filter", "poses", "landmarks", "rmse_position", "final_error_m", "latency_ms_p50", "latency_ms_p99")}
       for e in summary.get("estimators", [])]
res = {"deployment": "soak", "seconds": soak_s, "warmup_s": warmup_s, "window_s": WIN, "bound_pct": bound,
       "launcher_exit_code": rc, "all_pass": all(p["pass"] for p in procs.values()) and rc == 0,
       "processes": procs, "estimators": est,
       "frames_published": summary.get("frames_published"), "frames_processed": summary.get("frames_processed"),
       "latency_ms_p50": summary.get("latency_ms_p50"), "latency_ms_p99": summary.get("latency_ms_p99"),
       "services": summary.get("services"), "status": status}
json.dump(res, open(out, "w"), indent=2)


def f(x, fmt):
    return format(x, fmt) if x is not None else "  n/a"


for n, p in procs.items():
    extra = ""
    if "growth_mb_per_keyframe" in p:
        extra = f"  ({p['growth_mb_per_keyframe']:.3f} MB/keyframe"
        if "growth_excluding_database_pct" in p:
            extra += f", database {p['database_mb_per_keyframe']:.3f} MB/keyframe; excl. database {p['growth_excluding_database_pct']:+.1f} %"
        extra += ")"
    print(f"  {n:16s} warm-up {f(p['rss_mb_warmup'], '7.1f')} MB  end {f(p['rss_mb_end'], '7.1f')} MB  "
          f"max {f(p['rss_mb_max_run'], '7.1f')} MB  growth {f(p['growth_pct'], '+6.1f')} % "
          f"trend {f(p['growth_pct_trend'], '+6.1f')} % "
          f"(2nd half {f(p['growth_pct_second_half'], '+5.1f')} %)  {'pass' if p['pass'] else 'FAIL'}{extra}", file=sys.stderr)
for e in est:
    print(f"  {e['filter']:6s} rmse {e['rmse_position']} m  latency p50 {e['latency_ms_p50']} ms  landmarks {e['landmarks']}",
          file=sys.stderr)

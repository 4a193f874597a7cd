#!/usr/bin/env python3
"""How correlated over frames the stereo points of one track are (the data behind
pipeline.measurement_cov_scale / track_correlation on rendered worlds).

Reads the CSV of `dvslam-sim --world W --point-errors FILE` (one line per stereo point of a static
landmark: its error against the true surface point in B and the front-end's covariance), whitens each
error with its covariance, and prints
  - the whitened errors' variance per axis and the mean NEES (3 = the covariance is honest per frame),
  - their autocorrelation rho(lag) along a track (lag in frames),
  - the inflation k(N) = Var(mean of N) / Var_iid = 1 + 2 sum_l (1 - l/N) rho(l): the factor by which N
    observations of one point are worth less than N independent ones.
Pure Python (no numpy), --json for a machine-readable summary.
"""
import argparse
import collections
import csv
import json
import math
import sys


def chol3(c):
    a, b, d, e, f, g = c  # xx xy xz yy yz zz
    l11 = math.sqrt(a)
    l21 = b / l11
    l31 = d / l11
    t = e - l21 * l21
    if t <= 0:
        raise ValueError
    l22 = math.sqrt(t)
    l32 = (f - l31 * l21) / l22
    t = g - l31 * l31 - l32 * l32
    if t <= 0:
        raise ValueError
    return l11, l21, l31, l22, l32, math.sqrt(t)


def whiten(e, c):
    l11, l21, l31, l22, l32, l33 = chol3(c)
    w1 = e[0] / l11
    w2 = (e[1] - l21 * w1) / l22
    w3 = (e[2] - l31 * w1 - l32 * w2) / l33
    return (w1, w2, w3)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="dvslam-sim --point-errors output")
    ap.add_argument("--max-lag", type=int, default=30, help="longest lag (frames)")
    ap.add_argument("--outlier-nees", type=float, default=100.0,
                    help="drop points with a NEES above this (wrong associations, not noise)")
    ap.add_argument("--json", action="store_true", help="print a JSON summary")
    a = ap.parse_args()

    frames = {}
    tracks = collections.defaultdict(list)
    n = n_bad = n_out = 0
    nees_sum = 0.0
    var = [0.0, 0.0, 0.0]
    with open(a.csv) as fh:
        for row in csv.DictReader(fh):
            t = int(row["t_ns"])
            k = frames.setdefault(t, len(frames))
            e = (float(row["ex"]), float(row["ey"]), float(row["ez"]))
            c = tuple(float(row[x]) for x in ("cxx", "cxy", "cxz", "cyy", "cyz", "czz"))
            try:
                w = whiten(e, c)
            except (ValueError, ZeroDivisionError):
                n_bad += 1
                continue
            q = w[0] ** 2 + w[1] ** 2 + w[2] ** 2
            if q > a.outlier_nees:
                n_out += 1
                continue
            n += 1
            nees_sum += q
            for i in range(3):
                var[i] += w[i] ** 2
            tracks[int(row["track"])].append((k, w))
    if n == 0:
        sys.exit("no usable point in " + a.csv)
    L = a.max_lag
    num = [0.0] * (L + 1)
    cnt = [0] * (L + 1)
    for seq in tracks.values():
        by_frame = dict(seq)
        for k, w in seq:
            for lag in range(L + 1):
                w2 = by_frame.get(k + lag)
                if w2 is None:
                    continue
                num[lag] += w[0] * w2[0] + w[1] * w2[1] + w[2] * w2[2]
                cnt[lag] += 1
    c0 = num[0] / cnt[0]
    rho = [(num[l] / cnt[l]) / c0 if cnt[l] else 0.0 for l in range(L + 1)]

    def inflation(N):
        return 1.0 + 2.0 * sum((1.0 - l / N) * rho[l] for l in range(1, min(N, L + 1)))

    lengths = sorted(len(s) for s in tracks.values())
    out = {
        "points": n, "rejected_covariance": n_bad, "outliers": n_out, "tracks": len(tracks),
        "median_track_points": lengths[len(lengths) // 2],
        "mean_nees": nees_sum / n, "whitened_variance": [v / n for v in var],
        "rho": {str(l): rho[l] for l in range(1, L + 1)},
        "inflation": {str(N): inflation(N) for N in (2, 5, 10, 20, 30, 60)},
    }
    if a.json:
        print(json.dumps(out, indent=1))
        return
    print("%d points of %d tracks (median %d points a track); %d outliers (NEES > %g), %d bad covariances" %
          (n, len(tracks), out["median_track_points"], n_out, a.outlier_nees, n_bad))
    print("mean NEES %.2f (3 = honest per frame); whitened variance x/y/z %.2f %.2f %.2f" %
          ((out["mean_nees"],) + tuple(out["whitened_variance"])))
    print("rho(lag): " + " ".join("%d:%.2f" % (l, rho[l]) for l in (1, 2, 3, 5, 10, 15, 20, 30) if l <= L))
    print("inflation k(N): " + " ".join("N=%s:%.1f" % (N, v) for N, v in out["inflation"].items()))


if __name__ == "__main__":
    main()

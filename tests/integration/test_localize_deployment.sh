#!/usr/bin/env bash
# Issue 20, live: an estimator started in a saved map without a pose (deploy/localize.yaml).
#   1. mapping: the drivers, the front-end and the EKF for DURATION s; SIGUSR2 halfway asks for the map
#      (written on request), and the EKF writes it again at shutdown.
#   2. localize: the same drivers and front-end, the estimator of config/estimator_localize.yaml loading
#      that map (a derived config naming it): it relocalizes, tracks in the map's frame, says so on its
#      diagnostics and status (tracking.relocalized, no tracking.lost), no checkpoint, no map growth.
#   3. extend: the same map as the start of a mapping session, 15 s longer (relocalized, the map's
#      landmarks brought back as they come into view, extend.associations, new ones beyond the mapped
#      stretch), which writes the map again with all of it.
#   4. a corrupt map: the estimator says why, counts map.load_failed.<kind> and maps from scratch.
# (Both sessions drive the same route from the same start: the offline dvslam-sim --relocalize-trials
# test covers other laps, other noise and a kidnap.)
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
DURATION="${DVSLAM_TEST_DURATION:-25}"
OUT="$(mktemp -d)"
trap 'rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
mkdir -p "$OUT/cfg"
deployment() {  # <file> <estimator config> <instance>
  cat > "$1" <<YAML
deployment: {name: localize-test, transport: {profile: dvslam_local}, startup_delay_s: 3, stop_timeout_s: 10}
services:
  - {name: estimator-$3, program: dvslam-estimator, config: $2, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: $SRC/deploy/config/frontend.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: $SRC/deploy/config/odometry_synthetic.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: $SRC/deploy/config/camera_synthetic.yaml, role: source}
evaluator: {enabled: true, estimators: [$3], camera_service: camera, frontend_service: frontend, drain_s: 3, progress_period_s: 10}
YAML
}
launch() {  # <label> <deployment> [duration]
  local d="${3:-$DURATION}"
  "$BIN/dvslam-launch" "$2" --duration "$d" --timeout $((d + 90)) --out "$OUT/$1" > "$OUT/$1.log" 2>&1 || {
    rc=$?; tail -40 "$OUT/$1.log"; echo "FAIL [$1]: dvslam-launch exited with $rc"; exit 1; }
}
cp "$SRC/deploy/config/estimator_ekf.yaml" "$OUT/cfg/ekf.yaml"
deployment "$OUT/map.yaml" "$OUT/cfg/ekf.yaml" ekf
# Halfway, SIGUSR2 asks the estimator for its map now (it writes it again at shutdown).
( sleep $((DURATION / 2 + 4)); pkill -USR2 -f -- "--config $OUT/cfg/ekf.yaml" || echo "no estimator to signal" ) &
launch mapping "$OUT/map.yaml"
wait
MAP="$OUT/mapping/state/ekf.map"
[[ -f "$MAP" ]] || { echo "FAIL [mapping]: no map $MAP"; exit 1; }
echo "mapping: $("$BIN/dvslam-map" info "$MAP" | python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["landmarks"], "landmarks,", j["file_bytes"], "bytes")')"
sed -e "s|load: [^,}]*|load: $MAP|" "$SRC/deploy/config/estimator_localize.yaml" > "$OUT/cfg/localize.yaml"
grep -q "load: $MAP" "$OUT/cfg/localize.yaml" || { echo "FAIL: cannot derive the localize config"; exit 1; }
deployment "$OUT/loc.yaml" "$OUT/cfg/localize.yaml" loc
launch localize "$OUT/loc.yaml"
# extend: the same map as the start of a mapping session that adds to it and writes the result.
sed -e "s|load: [^,}]*|load: $MAP|" -e "s|mode: localize}|mode: extend, save_on_exit: true}|" "$SRC/deploy/config/estimator_localize.yaml" > "$OUT/cfg/extend.yaml"
grep -q "mode: extend, save_on_exit: true" "$OUT/cfg/extend.yaml" || { echo "FAIL: cannot derive the extend config"; exit 1; }
deployment "$OUT/extend.yaml" "$OUT/cfg/extend.yaml" loc
launch extend "$OUT/extend.yaml" $((DURATION + 15))  # 15 s of route the map has not seen
"$BIN/dvslam-map" info "$MAP" > "$OUT/map1.json"
"$BIN/dvslam-map" info "$OUT/extend/state/loc.map" --ids > "$OUT/map2.json" || { echo "FAIL [extend]: no map written"; exit 1; }
printf 'DVSLAM01 this is not a map\n' > "$OUT/corrupt.map"
sed -e "s|load: [^,}]*|load: $OUT/corrupt.map|" "$SRC/deploy/config/estimator_localize.yaml" > "$OUT/cfg/corrupt.yaml"
deployment "$OUT/corrupt.yaml" "$OUT/cfg/corrupt.yaml" loc
launch corrupt "$OUT/corrupt.yaml"
python3 - "$OUT" "$DURATION" <<'PY'
import json, os, sys
out, duration = sys.argv[1], float(sys.argv[2])
bad = []
def summary(label): return json.load(open(f"{out}/{label}/summary.json"))
def status(s, name): return s.get("status", {}).get(name, {})
for label in ("mapping", "localize", "extend", "corrupt"):
    for svc in summary(label)["services"]:
        if svc["exit_code"] != 0 or svc["restarts"] != 0: bad.append(f"[{label}] {svc['name']} exit {svc['exit_code']} restarts {svc['restarts']}")
m = summary("mapping")["estimators"][0]
mc = status(summary("mapping"), "estimator-ekf").get("counters", {})
if mc.get("map.written") != 2: bad.append(f"[mapping] map.written {mc.get('map.written')} (1 on request + 1 at shutdown expected)")
if "map on request" not in open(f"{out}/mapping.log", errors="replace").read(): bad.append("[mapping] no map written on request")
s = summary("localize"); e = s["estimators"][0]
c = status(s, "estimator-loc").get("counters", {})
print(f"  [mapping] ekf: {m['poses']} poses, rmse {m['rmse_position']:.4f} m")
print(f"  [localize] loc: {e['poses']} poses, rmse {e['rmse_position']:.4f} m; counters {c}; status '{status(s, 'estimator-loc').get('message', '')}'")
min_poses = int(0.5 * 10 * duration)
if e["poses"] < min_poses: bad.append(f"[localize] {e['poses']} poses < {min_poses}")
if not e["rmse_position"] <= 0.10: bad.append(f"[localize] rmse {e['rmse_position']} > 0.10")
if c.get("map.loaded") != 1: bad.append("[localize] map.loaded != 1")
if c.get("tracking.relocalized", 0) < 1: bad.append("[localize] never relocalized")
if c.get("tracking.lost", 0) != 0: bad.append(f"[localize] lost {c.get('tracking.lost')} times on a normal run")
tr = e["tracking"]  # the evaluator's view of the diagnostics' tracking state
print(f"  [localize] evaluator: relocalized {tr['relocalizations']}x, after {tr['time_to_relocalize_s']} s of frames, error {tr['error_at_relocalization_m']} m, lost {tr['lost']}x")
if tr["relocalizations"] != 1 or tr["lost"] != 0: bad.append(f"[localize] evaluator tracking {tr}")
if not (tr["time_to_relocalize_s"] is not None and tr["time_to_relocalize_s"] <= 2.0): bad.append(f"[localize] time to relocalize {tr['time_to_relocalize_s']}")
if not (tr["error_at_relocalization_m"] is not None and tr["error_at_relocalization_m"] <= 0.10): bad.append(f"[localize] error at relocalization {tr['error_at_relocalization_m']}")
if any(k.startswith("checkpoint.written") for k in c): bad.append("[localize] wrote checkpoints")
if os.path.exists(f"{out}/localize/state/loc.map"): bad.append("[localize] wrote a map")
xs = summary("extend"); xe = xs["estimators"][0]
xc = status(xs, "estimator-loc").get("counters", {})
m1, m2 = json.load(open(f"{out}/map1.json")), json.load(open(f"{out}/map2.json"))
old_ids = sum(1 for i in m2["landmark_ids"] if i >= 2**61)  # runtime::MapExtension::kMapIdBase: the loaded map's
print(f"  [extend] loc: {xe['poses']} poses, rmse {xe['rmse_position']:.4f} m; relocalized {xc.get('tracking.relocalized')}, "
      f"associations {xc.get('extend.associations')}; map {m1['landmarks']} -> {m2['landmarks']} landmarks ({old_ids} of the loaded "
      f"map's, {m2['landmarks'] - old_ids} new; merged {xc.get('map.merged', 0)}, culled {xc.get('map.culled', 0)}, "
      f"reactivated {xc.get('map.reactivated', 0)})")
if xe["poses"] < min_poses or not xe["rmse_position"] <= 0.10: bad.append(f"[extend] {xe['poses']} poses, rmse {xe['rmse_position']}")
if xc.get("tracking.relocalized") != 1: bad.append(f"[extend] relocalized {xc.get('tracking.relocalized')} (1 expected)")
xt = xe["tracking"]
print(f"  [extend] evaluator: relocalized {xt['relocalizations']}x after {xt['time_to_relocalize_s']} s, error {xt['error_at_relocalization_m']} m")
if xt["relocalizations"] != 1 or not (xt["error_at_relocalization_m"] is not None and xt["error_at_relocalization_m"] <= 0.10):
    bad.append(f"[extend] evaluator tracking {xt}")
if xc.get("extend.associations", 0) < 100: bad.append(f"[extend] only {xc.get('extend.associations', 0)} tracks associated with the map")
# The map policy fuses duplicates and culls what stayed unconfirmed (map.merged, map.culled) in the
# loaded landmarks too once they are back in the filter: most of the map stays, under its ids.
if m2["landmarks"] < 0.85 * m1["landmarks"]: bad.append(f"[extend] the written map lost landmarks ({m1['landmarks']} -> {m2['landmarks']})")
if m2["landmarks"] - old_ids < 50: bad.append(f"[extend] {m2['landmarks'] - old_ids} new landmarks over 15 s of unmapped route")
if old_ids < 0.7 * m1["landmarks"]: bad.append(f"[extend] only {old_ids} of the loaded map's {m1['landmarks']} landmarks in the written map")
cs = summary("corrupt"); ce = cs["estimators"][0]
cc = status(cs, "estimator-loc").get("counters", {})
failed = {k: v for k, v in cc.items() if k.startswith("map.load_failed.")}
print(f"  [corrupt] loc: {ce['poses']} poses, rmse {ce['rmse_position']:.4f} m (mapping from scratch); {failed}")
if not failed: bad.append("[corrupt] no map.load_failed.<kind> counted")
if ce["poses"] < min_poses or not ce["rmse_position"] <= 0.15: bad.append(f"[corrupt] did not map from scratch: {ce['poses']} poses, rmse {ce['rmse_position']}")
log = open(f"{out}/corrupt.log", errors="replace").read()
if "mapping from scratch instead" not in log: bad.append("[corrupt] the log does not say it maps from scratch")
if bad: print("FAIL: " + "; ".join(bad)); sys.exit(1)
print("PASS: localize deployment")
PY

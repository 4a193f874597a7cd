#!/usr/bin/env bash
# Fault tests of the split deployment (issue #9), in two network namespaces this test creates, joined
# by one link (robot: the drivers of deploy/robot.yaml; backend: the estimators and the evaluator).
# Three runs of DVSLAM_TEST_DURATION seconds; the camera starts 3 s after the robot's services, so
# every instance that is compared begins at frame 0 (the pipeline is deterministic: two instances on the
# same frames agree to the last digit until a fault).
#   kill        front-end on the backend (deploy/backend.yaml); estimators ekf, ekf_ref (the same
#               config under another instance name) and asvsf on the same live stream; `kill -9` of ekf
#               at DVSLAM_KILL_AT_S: the launcher restarts it, it resumes from its newest checkpoint and
#               its replay readers (TRANSIENT_LOCAL) get the odometry and feature frames it missed from
#               the writers' histories. Asserted: RMSE(ekf) <= 1.2 x RMSE(ekf_ref) of the same run, poses
#               within 15 s of the kill, every landmark of the checkpoint it resumed from in its final map
#               (unless the map policy fused or culled it in the uninterrupted instance too).
#   partition   the link down for DVSLAM_PARTITION_S (5) s (ip link set down/up): no service restarts
#               or fails, the estimators publish live poses again within 5 s of the link returning,
#               RMSE(ekf) <= 1.2 x the same run's uninterrupted ekf_ref and within
#               DVSLAM_TEST_RMSE_BOUND (0.15 m).
#   netem       10 % packet loss + 50 ms delay each way: poses keep coming, RMSE(ekf) <= 1.5 x ekf_ref
#               and within twice the bound, every frame published reached the estimators or is counted
#               as dropped on the status topic.
# Layout of partition and netem (DVSLAM_FAULTS_FRONTEND):
#   robot (default)  the front-end and ekf_ref on the robot, ekf on the backend: the compact
#               feature frames (~210 B a feature) cross the link, reliable with 15 s of history, so an
#               outage delays frames but loses none, and ekf_ref, which sees the same frames without the
#               link, is the uninterrupted run.
#   backend     the DESIGN default, front-end on the backend, plus a reference front-end and ekf_ref on
#               the robot on their own topic (rt/dvslam/ref/features): the raw images cross the link and
#               the ones of an outage are gone (KEEP_LAST 4: 6 MB/s is not worth buffering), so ekf
#               dead-reckons through it; the ratio is reported, not asserted (1.65x / 1.91x measured).
# The link is a TUN device in each namespace joined by the user-space relay tests/linkem (netns_lib.sh
# netns_setup_tun): loss and delay without the sch_netem kernel module, which `tc netem` needs and
# some CI kernels lack. DVSLAM_FAULTS="kill partition netem" selects runs (the kill run's clean
# instances are asvsf's reference, so it always runs, with or without its kill).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
DURATION="${DVSLAM_TEST_DURATION:-36}"
KILL_AT="${DVSLAM_KILL_AT_S:-15}"
PART_AT="${DVSLAM_PARTITION_AT_S:-14}"
PART_S="${DVSLAM_PARTITION_S:-5}"
FAULTS="${DVSLAM_FAULTS:-kill partition netem}"
command -v python3 >/dev/null || { echo "test_faults: python3 missing" >&2; exit 1; }
source "$HERE/netns_lib.sh"
netns_setup_tun f
OUT="${DVSLAM_TEST_OUT:-$(mktemp -d)}"
mkdir -p "$OUT"
[[ -n "${DVSLAM_TEST_OUT:-}" ]] || trap 'netns_cleanup; rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
now_ns() { date +%s%N; }

# The backend deployment: the real service configs, plus a second EKF instance as the reference.
mkdir -p "$OUT/cfg"
sed -e 's/name: estimator-ekf}/name: estimator-ekfref}/' -e 's/instance: ekf$/instance: ekf_ref/' \
  "$SRC/deploy/config/estimator_ekf.yaml" > "$OUT/cfg/estimator_ekf_ref.yaml"
grep -q "instance: ekf_ref" "$OUT/cfg/estimator_ekf_ref.yaml" || { echo "FAIL: cannot derive the reference config"; exit 1; }
# The camera's first frame is due 3 s after the robot's launcher started (start_delay_s; its odometry
# starts at once): by then every front-end and estimator has matched the streams, so the instances that
# are compared all begin at frame 0.
{ cat "$SRC/deploy/config/camera_synthetic.yaml"; echo "  start_delay_s: 3"; } > "$OUT/cfg/camera.yaml"
# The same-run reference of the partition and netem runs in the DESIGN layout: a second front-end and the
# reference EKF on the robot, on their own features topic, so their images never cross the faulty link.
REF_TOPIC=rt/dvslam/ref/features
sed -e 's/name: frontend}/name: frontend-ref}/' -e "s|^feature_frontend:|feature_frontend:\n  features_topic: $REF_TOPIC|" \
  "$SRC/deploy/config/frontend.yaml" > "$OUT/cfg/frontend_ref.yaml"
sed -e "s|^estimator:|estimator:\n  features_topic: $REF_TOPIC|" "$OUT/cfg/estimator_ekf_ref.yaml" > "$OUT/cfg/estimator_ekf_ref_own.yaml"
grep -q "features_topic: $REF_TOPIC" "$OUT/cfg/frontend_ref.yaml" && grep -q "features_topic: $REF_TOPIC" "$OUT/cfg/estimator_ekf_ref_own.yaml" ||
  { echo "FAIL: cannot derive the reference front-end config"; exit 1; }
FRONTEND_SIDE="${DVSLAM_FAULTS_FRONTEND:-robot}"
[[ "$FRONTEND_SIDE" == backend || "$FRONTEND_SIDE" == robot ]] || { echo "test_faults: DVSLAM_FAULTS_FRONTEND=backend|robot" >&2; exit 2; }
svc() {  # <name> <program> <config>
  echo "  - {name: $1, program: $2, config: $3, restart: on-failure}"
}
robot_file() {  # <file> <0|1|ref>: the drivers (1: + the front-end and the reference estimator; ref: + the
               # reference front-end and estimator on REF_TOPIC)
  {
    echo "deployment: {name: robot-faults, transport: {profile: dvslam_wifi}, startup_delay_s: 1, stop_timeout_s: 10}"
    echo "services:"
    echo "  - {name: odometry, program: dvslam-odometry-bridge, config: $SRC/deploy/config/odometry_synthetic.yaml, role: source, restart: on-failure}"
    echo "  - {name: camera, program: dvslam-camera-capture, config: $OUT/cfg/camera.yaml, role: source, restart: on-failure}"
    if [[ "$2" == 1 ]]; then
      svc frontend dvslam-feature-frontend "$SRC/deploy/config/frontend.yaml"
      svc estimator-ekfref dvslam-estimator "$OUT/cfg/estimator_ekf_ref.yaml"
    elif [[ "$2" == ref ]]; then
      svc frontend-ref dvslam-feature-frontend "$OUT/cfg/frontend_ref.yaml"
      svc estimator-ekfref dvslam-estimator "$OUT/cfg/estimator_ekf_ref_own.yaml"
    fi
  } > "$1"
}
backend_file() {  # <file> <with_frontend 0|1> <ekf_ref on the robot 0|1> <estimators...> (ekf_ref: the reference instance)
  local f="$1" fe="$2" ref_on_robot="$3"; shift 3
  local evaluated="$*"
  [[ "$ref_on_robot" == 0 ]] || evaluated="ekf_ref $*"
  {
    echo "deployment: {name: backend-faults, transport: {profile: dvslam_wifi}, startup_delay_s: 2, stop_timeout_s: 10}"
    echo "services:"
    for e in "$@"; do
      if [[ "$e" == ekf_ref ]]; then svc estimator-ekfref dvslam-estimator "$OUT/cfg/estimator_ekf_ref.yaml"
      else svc "estimator-$e" dvslam-estimator "$SRC/deploy/config/estimator_$e.yaml"; fi
    done
    [[ "$fe" == 0 ]] || svc frontend dvslam-feature-frontend "$SRC/deploy/config/frontend.yaml"
    echo "evaluator: {enabled: true, estimators: [$(echo $evaluated | tr ' ' ',')], camera_service: camera, frontend_service: frontend, drain_s: 4, progress_period_s: 10}"
  } > "$f"
}

# run <label> <fault-function> <estimators...>: backend first, then the robot; the fault function runs
# in the background with the run's start time in T0_NS.
run() {  # <label> <fault-function> <frontend side: backend|robot|backend+ref> <estimators...>
  local label="$1" fault="$2" side="$3"; shift 3
  local fe_robot=0 robot_extra=0 note=""
  case "$side" in
    robot) fe_robot=1; robot_extra=1; note=" (+ ekf_ref on the robot)" ;;
    backend+ref) robot_extra=ref; note=" (+ frontend-ref and ekf_ref on the robot, on $REF_TOPIC)" ;;
  esac
  robot_file "$OUT/$label-robot.yaml" "$robot_extra"
  backend_file "$OUT/$label.yaml" "$((1 - fe_robot))" "$([[ $robot_extra == 0 ]] && echo 0 || echo 1)" "$@"
  echo "== $label: ${DURATION} s, front-end on the ${side%+ref}, estimators $*$note"
  in_backend "$BIN/dvslam-launch" "$OUT/$label.yaml" --duration $((DURATION + 14)) --timeout $((DURATION + 120)) \
    --out "$OUT/$label-backend" > "$OUT/$label-backend.log" 2>&1 &
  local backend_pid=$!
  sleep 4
  T0_NS=$(now_ns)
  export T0_NS
  local fault_pid=""
  if [[ "$fault" != none ]]; then "$fault" "$label" & fault_pid=$!; fi
  if ! in_robot "$BIN/dvslam-launch" "$OUT/$label-robot.yaml" --duration "$DURATION" --timeout $((DURATION + 60)) \
      --out "$OUT/$label-robot" > "$OUT/$label-robot.log" 2>&1; then
    tail -20 "$OUT/$label-robot.log"; echo "FAIL [$label]: robot launcher failed"; exit 1
  fi
  [[ -z "$fault_pid" ]] || wait "$fault_pid" || { echo "FAIL [$label]: fault injection failed"; exit 1; }
  if ! wait "$backend_pid"; then tail -30 "$OUT/$label-backend.log"; echo "FAIL [$label]: backend launcher failed"; exit 1; fi
}

sleep_until() {  # seconds after T0_NS
  local target=$(( T0_NS + $1 * 1000000000 ))
  while (( $(now_ns) < target )); do sleep 0.05; done
}

kill_ekf() {
  sleep_until "$KILL_AT"
  local pid
  for pid in $(ip netns pids "$NS_BACKEND"); do
    if tr '\0' '\n' < "/proc/$pid/cmdline" 2>/dev/null | grep -qx -- "$SRC/deploy/config/estimator_ekf.yaml"; then
      # What a restart can resume from: the newest valid checkpoint at the moment of the crash.
      kill -9 "$pid"
      echo "$(now_ns)" > "$OUT/kill_ns"
      cp -r "$OUT/kill-backend/state" "$OUT/state-at-kill"
      echo "  [kill] kill -9 estimator-ekf (pid $pid) at $KILL_AT s"
      return 0
    fi
  done
  echo "  [kill] no estimator-ekf process found in $NS_BACKEND" >&2
  return 1
}

partition() {
  sleep_until "$PART_AT"
  link_down
  echo "$(now_ns)" > "$OUT/link_down_ns"
  echo "  [partition] link down at $PART_AT s"
  sleep "$PART_S"
  link_up
  echo "$(now_ns)" > "$OUT/link_up_ns"
  echo "  [partition] link up after $PART_S s"
}

netem() {
  link_impair 0.1 50
  cp "$LINKEM_STATS" "$OUT/linkem-before.json" 2>/dev/null || echo '{"a_to_b": {"dropped": 0, "forwarded": 0}, "b_to_a": {"dropped": 0, "forwarded": 0}}' > "$OUT/linkem-before.json"
  echo "  [netem] 10 % packet loss, 50 ms delay each way (linkem)"
  sleep_until $((DURATION + 2))
  sleep 1.5
  cp "$LINKEM_STATS" "$OUT/linkem-after.json"
  link_impair 0 0
}

run kill "$([[ " $FAULTS " == *" kill "* ]] && echo kill_ekf || echo none)" backend ekf ekf_ref asvsf
if [[ " $FAULTS " == *" kill "* ]]; then
  "$BIN/dvslam-checkpoint" info "$OUT/state-at-kill" --prefix ekf --ids > "$OUT/checkpoint-at-kill.json" ||
    { echo "FAIL [kill]: no valid checkpoint at the time of the kill"; exit 1; }
fi
FAULT_LAYOUT="$FRONTEND_SIDE"; [[ "$FRONTEND_SIDE" == robot ]] || FAULT_LAYOUT=backend+ref
# The backend's estimators in partition and netem (DVSLAM_FAULTS_ESTIMATORS, default ekf): robot and
# backend share this machine's cores, and after an outage the backlog is processed at 1.5x real time at
# best with a second estimator competing (measured 15.6 frames/s): "ekf asvsf" adds the ASVSF, reported.
FAULT_ESTIMATORS="${DVSLAM_FAULTS_ESTIMATORS:-ekf}"
[[ " $FAULT_ESTIMATORS " == *" ekf "* ]] || { echo "test_faults: DVSLAM_FAULTS_ESTIMATORS must include ekf" >&2; exit 2; }
[[ " $FAULTS " != *" partition "* ]] || run partition partition "$FAULT_LAYOUT" $FAULT_ESTIMATORS
[[ " $FAULTS " != *" netem "* ]] || run netem netem "$FAULT_LAYOUT" $FAULT_ESTIMATORS

python3 - "$OUT" "$DURATION" "$FAULTS" "$PART_S" "${DVSLAM_TEST_RMSE_BOUND:-0.15}" "$FRONTEND_SIDE" <<'PY'
import csv, json, os, sys
out, duration, faults, part_s, bound = sys.argv[1], float(sys.argv[2]), sys.argv[3].split(), float(sys.argv[4]), float(sys.argv[5])
frontend_side = sys.argv[6]
bad = []
def summary(label):
    return json.load(open(f"{out}/{label}-backend/summary.json"))
def est(s, name):
    for e in s["estimators"]:
        if e["filter"] == name: return e
    bad.append(f"no result for {name}"); return {"rmse_position": float("nan"), "poses": 0}
def services_ok(s, label, allow_restart=()):
    for svc in s["services"]:
        if svc["exit_code"] != 0: bad.append(f"[{label}] {svc['name']} exit {svc['exit_code']}")
        if svc["restarts"] and svc["name"] not in allow_restart: bad.append(f"[{label}] {svc['name']} restarted {svc['restarts']}x")
def poses(label, name):
    return list(csv.DictReader(open(f"{out}/{label}-backend/poses_{name}.csv")))
def status(s, service):
    for k, v in s.get("status", {}).items():
        if k == service: return v
    return {}
def read_ns(name):
    return int(open(f"{out}/{name}").read())

ref = summary("kill")
ref_asvsf = est(ref, "asvsf")["rmse_position"]
min_poses = int(0.5 * 10 * duration)
def reference(s, label):
    r = est(s, "ekf_ref")
    print(f"  [{label}] reference ekf_ref (uninterrupted, same run): rmse {r['rmse_position']:.4f} m, {r['poses']} poses")
    if r["poses"] < min_poses: bad.append(f"[{label}] ekf_ref: {r['poses']} poses < {min_poses}")
    return r["rmse_position"]
def ratio_check(label, e, ref_rmse, limit):
    ratio = e["rmse_position"] / ref_rmse
    if ratio > limit: bad.append(f"[{label}] ekf rmse {e['rmse_position']:.4f} m = {ratio:.2f} x the same run's ekf_ref > {limit}")
    return ratio
def frames_accounted(s, label, names):
    """Every frame the front-end published reached each estimator (processed) or is counted as dropped."""
    fe = status(s, "frontend")
    for name in names:
        st = status(s, f"estimator-{name}")
        acc = st.get("processed", 0) + st.get("dropped", 0) + st.get("counters", {}).get("replay.already_processed", 0)
        print(f"  [{label}] {name}: front-end published {fe.get('processed')} frames; processed {st.get('processed')}, "
              f"counted dropped {st.get('dropped')} {dict((k, v) for k, v in st.get('counters', {}).items() if k.startswith('dropped.'))}")
        if fe.get("processed") is None or acc + 15 < fe["processed"]:
            bad.append(f"[{label}] {name}: {fe.get('processed')} frames published, only {acc} processed or counted")
print(f"  [reference] asvsf (backend, kill run) rmse {ref_asvsf:.4f} m, poses {est(ref, 'asvsf')['poses']}")
if est(ref, "asvsf")["poses"] < min_poses: bad.append(f"[reference] asvsf: {est(ref, 'asvsf')['poses']} poses < {min_poses}")

if "kill" in faults:
    services_ok(ref, "kill", allow_restart=("estimator-ekf",))
    ref_ekf = reference(ref, "kill")
    restarts = next(s["restarts"] for s in ref["services"] if s["name"] == "estimator-ekf")
    if restarts != 1: bad.append(f"[kill] estimator-ekf restarted {restarts}x, expected 1")
    k = est(ref, "ekf")
    ratio = ratio_check("kill", k, ref_ekf, 1.2)
    kill_ns = read_ns("kill_ns")
    after = [int(p["rx_wall_ns"]) for p in poses("kill", "ekf") if p["rx_wall_ns"] and int(p["rx_wall_ns"]) > kill_ns]
    gap_s = (min(after) - kill_ns) * 1e-9 if after else float("inf")
    ck = json.load(open(f"{out}/checkpoint-at-kill.json"))
    ids = set(ck["landmark_ids"])
    final = {int(r["id"]) for r in csv.DictReader(open(f"{out}/kill-backend/map_ekf.csv"))}
    ref_final = {int(r["id"]) for r in csv.DictReader(open(f"{out}/kill-backend/map_ekf_ref.csv"))}
    # The map policy fuses archived duplicates and culls landmarks seen fewer than 3 times in both
    # instances alike (the same frames): "lost" is what the uninterrupted instance kept and the
    # restarted one does not have.
    policy = sorted((ids - ref_final) - final)
    lost = sorted((ids & ref_final) - final)
    st = status(ref, "estimator-ekf").get("counters", {})
    print(f"  [kill] ekf rmse {k['rmse_position']:.4f} m = {ratio:.2f} x the same run's ekf_ref ({ref_ekf:.4f}); {k['poses']} poses; "
          f"first pose {gap_s:.2f} s after the kill; resumed checkpoint: frame {ck['frames']}, t {ck['stamp_s']:.1f} s, "
          f"{len(ids)} landmarks ({ck['landmarks_in_filter']} in the filter); lost {len(lost)} (fused or culled in both instances {len(policy)}); final map {len(final)} vs "
          f"uninterrupted {len(ref_final)} landmarks; replayed frames already processed {st.get('replay.already_processed', 0)}")
    if k["rmse_position"] > bound: bad.append(f"[kill] rmse {k['rmse_position']:.3f} > {bound}")
    # restart (< 1 s) + rediscovery of the new participant across the link (2.5-8 s measured) + replay
    if gap_s > 15: bad.append(f"[kill] first pose {gap_s:.1f} s after the kill (> 15 s)")
    if lost: bad.append(f"[kill] {len(lost)} landmarks of the checkpoint missing from the final map: {lost[:10]}")
    if not after: bad.append("[kill] no pose after the restart")
    if st.get("replay.already_processed", 0) == 0: bad.append("[kill] the restarted ekf got no replayed frame")

kill_ref_ekf = est(ref, "ekf_ref")["rmse_position"]
def has(s, name): return any(e["filter"] == name for e in s["estimators"])
def compare(s, label, name, limit):
    """ekf against the same run's ekf_ref: asserted with the front-end on the robot (the features are
    buffered across the outage), reported with it on the backend (the images of the outage are gone);
    asvsf against the kill run's asvsf, another run: reported."""
    e = est(s, name)
    if name == "ekf" and has(s, "ekf_ref"):
        r = reference(s, label)
        if frontend_side == "robot":
            return f"{ratio_check(label, e, r, limit):.2f} x the same run's ekf_ref"
        return f"{e['rmse_position'] / r:.2f} x the same run's ekf_ref (images lost on the link: reported, not asserted)"
    clean = kill_ref_ekf if name == "ekf" else ref_asvsf
    return f"{e['rmse_position'] / clean:.2f} x the kill run's {'ekf_ref' if name == 'ekf' else name} (another run: reported)"

if "partition" in faults:
    s = summary("partition")
    services_ok(s, "partition")
    up = read_ns("link_up_ns")
    for name in [e["filter"] for e in s["estimators"] if e["filter"] != "ekf_ref"]:
        e = est(s, name)
        live = [int(p["rx_wall_ns"]) for p in poses("partition", name)
                if p["rx_wall_ns"] and p["capture_wall_ns"] and int(p["rx_wall_ns"]) >= up
                and int(p["capture_wall_ns"]) >= up and int(p["rx_wall_ns"]) - int(p["capture_wall_ns"]) < 500_000_000]
        catch_up = (min(live) - up) * 1e-9 if live else float("inf")
        print(f"  [partition] {name}: rmse {e['rmse_position']:.4f} m = {compare(s, 'partition', name, 1.2)}; {e['poses']} poses; "
              f"live again {catch_up:.2f} s after the link returned; latency p50 {e['latency_ms_p50']:.1f} / p99 {e['latency_ms_p99']:.1f} ms")
        if e["rmse_position"] > bound: bad.append(f"[partition] {name} rmse {e['rmse_position']:.3f} > {bound}")
        if catch_up > 5.0: bad.append(f"[partition] {name} caught up after {catch_up:.2f} s > 5 s")
    print(f"  [partition] frames published {s['frames_published']}, processed {s['frames_processed']}")
    if frontend_side == "robot": frames_accounted(s, "partition", [e["filter"] for e in s["estimators"] if e["filter"] != "ekf_ref"])

if "netem" in faults:
    s = summary("netem")
    services_ok(s, "netem")
    for name in [e["filter"] for e in s["estimators"] if e["filter"] != "ekf_ref"]:
        e = est(s, name)
        print(f"  [netem] {name}: rmse {e['rmse_position']:.4f} m = {compare(s, 'netem', name, 1.5)}; {e['poses']} poses; "
              f"latency p50 {e['latency_ms_p50']:.1f} / p99 {e['latency_ms_p99']:.1f} ms")
        if e["rmse_position"] > 2 * bound: bad.append(f"[netem] {name} rmse {e['rmse_position']:.3f} > {2 * bound}")
        if e["poses"] < int(0.25 * 10 * duration): bad.append(f"[netem] {name}: only {e['poses']} poses")
    fe = status(s, "frontend")
    counters = {"received": fe.get("received"), "processed": fe.get("processed"), "dropped": fe.get("dropped"), **fe.get("counters", {})}
    print(f"  [netem] frames published {s['frames_published']}, processed {s['frames_processed']}; frontend status {counters}")
    if frontend_side == "robot":
        frames_accounted(s, "netem", [e["filter"] for e in s["estimators"] if e["filter"] != "ekf_ref"])
    else:  # the images cross the lossy link: frames are lost before the front-end, and counted there
        if s["frames_published"] <= s["frames_processed"]: bad.append("[netem] no lost frame (published <= processed)")
        if fe.get("counters", {}).get("dropped.lost_in_transit", 0) == 0: bad.append("[netem] frames lost on the link not counted on the status topic")
    before, after = json.load(open(f"{out}/linkem-before.json")), json.load(open(f"{out}/linkem-after.json"))
    lost = {d: after[d]["dropped"] - before[d]["dropped"] for d in ("a_to_b", "b_to_a")}
    sent = {d: lost[d] + after[d]["forwarded"] - before[d]["forwarded"] for d in ("a_to_b", "b_to_a")}
    print(f"  [netem] link: robot->backend {lost['a_to_b']} of {sent['a_to_b']} packets dropped, backend->robot {lost['b_to_a']} of {sent['b_to_a']}")
    if lost["a_to_b"] < 0.05 * sent["a_to_b"]: bad.append("[netem] the link did not drop ~10 % of the packets")
    # When the estimator started (the ground truth crosses the lossy link too): frames before it wait.
    for line in open(f"{out}/netem-backend.log", errors="replace"):
        if "estimator-ekf" in line and "initialized at" in line: print("  [netem] " + line.split("[info] ", 1)[-1].strip()[:160])

if bad:
    print("FAIL: " + "; ".join(bad)); sys.exit(1)
print("PASS: faults " + ", ".join(faults))
PY

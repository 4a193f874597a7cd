#!/usr/bin/env bash
# dvslam-place-recognition keeps its keyframe database across crashes and restarts (issue #9): the
# synthetic camera + front-end + place service of deploy/local.yaml under dvslam-launch;
#  1. `kill -9` of the place service mid-run: the launcher restarts it and it recovers the keyframes
#     journaled so far (snapshot + journal replay, at most the record being written lost);
#  2. a second launch on the same --out with --resume resumes exactly the keyframes the first run ended with.
set -euo pipefail
SRC="${DVSLAM_SOURCE_DIR:?}"
BIN="${DVSLAM_BINARY_DIR:?}/bin"
OUT="$(mktemp -d)"
LAUNCH=""
trap '[[ -n "$LAUNCH" ]] && kill "$LAUNCH" 2>/dev/null; rm -rf "$OUT"' EXIT
export DVSLAM_DOMAIN_ID="${DVSLAM_TEST_DOMAIN:-$((100 + RANDOM % 100))}"
LOG="$OUT/run/logs/place.log"
JOURNAL="$OUT/run/state/place/place-000000000001.journal"  # the first run's journal (after the empty snapshot 1)
fail() { echo "FAIL: $*"; tail -30 "$LOG" 2>/dev/null || true; exit 1; }
wait_for() {  # <timeout s> <description> <command...>: poll every 0.2 s
  local t="$1" what="$2"; shift 2
  for ((i = 0; i < t * 5; ++i)); do "$@" && return 0; sleep 0.2; done
  fail "timed out after $t s waiting for $what"
}
journal_over() { [[ -f "$JOURNAL" && $(stat -c %s "$JOURNAL") -gt $1 ]]; }
recoveries() { grep -c "place database recovered" "$LOG" 2>/dev/null || true; }
restarted() { [[ "$(recoveries)" -ge 2 ]]; }

echo "run 1 on domain $DVSLAM_DOMAIN_ID: kill -9 of the place service once it has journaled ~8 keyframes"
"$BIN/dvslam-launch" "$SRC/deploy/local.yaml" --only camera,frontend,place --no-evaluator --timeout 120 \
  --out "$OUT/run" > "$OUT/launch1.log" 2>&1 &
LAUNCH=$!
wait_for 60 "8 journaled keyframes" journal_over 3000000
pid="$(pgrep -P "$LAUNCH" -f -- "dvslam-place-recognition .*--name place" | head -1 || true)"
[[ -n "$pid" ]] || fail "no place service running"
kill -9 "$pid"
echo "  killed place (pid $pid) with a $(stat -c %s "$JOURNAL")-byte journal"
wait_for 30 "the restarted place service's recovery" restarted
size_after="$(stat -c %s "$JOURNAL")"
wait_for 30 "keyframes after the restart" journal_over $((size_after + 1000000))
kill -INT "$LAUNCH"
wait "$LAUNCH" || fail "launcher run 1 exited with $?"
LAUNCH=""
grep -q "place: exit 0, restarts 1" "$OUT/launch1.log" || { tail -20 "$OUT/launch1.log"; fail "place was not restarted once"; }
# the restarted instance's recovery line (the second "recovered" of the log)
rec="$(grep "place database recovered" "$LOG" | sed -n 2p)"
[[ -n "$rec" ]] || fail "the restarted place service logged no recovery"
echo "  after the restart: ${rec#*recovered }"
n_rec="$(sed -n 's/.* = \([0-9]*\) keyframes.*/\1/p' <<<"$rec")"
[[ "$n_rec" -ge 5 ]] || fail "only ${n_rec:-0} keyframes recovered after the crash"
grep -q "recovered with losses" "$LOG" && fail "recovery reported losses (only a torn last record is allowed)"
shutdown="$(grep "place database at shutdown" "$LOG" | tail -1)"
[[ -n "$shutdown" ]] || fail "no shutdown report in run 1"
n_saved="$(sed -n 's/.*at shutdown: \([0-9]*\) keyframes, \([0-9]*\) on disk.*/\1/p' <<<"$shutdown")"
n_disk="$(sed -n 's/.*at shutdown: \([0-9]*\) keyframes, \([0-9]*\) on disk.*/\2/p' <<<"$shutdown")"
[[ "$n_saved" == "$n_disk" ]] || fail "run 1 ended with $n_saved keyframes but $n_disk on disk"
[[ "$n_saved" -gt "$n_rec" ]] || fail "the restarted service added no keyframes ($n_saved <= $n_rec)"
echo "  run 1 ended with $n_saved keyframes, all journaled"

echo "run 2: 5 s on the same output folder with --resume"
"$BIN/dvslam-launch" "$SRC/deploy/local.yaml" --only camera,frontend,place --no-evaluator --duration 5 --timeout 60 --resume \
  --out "$OUT/run" > "$OUT/launch2.log" 2>&1 || fail "launcher run 2 exited with $?"
rec2="$(grep "place database recovered" "$LOG" | tail -1)"
echo "  run 2 start: ${rec2#*recovered }"
n_rec2="$(sed -n 's/.* = \([0-9]*\) keyframes.*/\1/p' <<<"$rec2")"
[[ "$n_rec2" == "$n_saved" ]] || fail "run 2 recovered ${n_rec2:-?} keyframes, run 1 saved $n_saved"
[[ "$rec2" != *"torn"* && "$rec2" != *"skipped"* ]] || fail "run 2 found damage after a clean shutdown"
echo "PASS: $n_rec keyframes recovered after kill -9, $n_saved resumed by the next launch"

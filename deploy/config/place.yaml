# place_recognition: keyframe database over the front-end's SURF descriptors; verified loops are
# published on rt/dvslam/place/match for every estimator. The vocabulary is trained at build time
# (tools/place/CMakeLists.txt: build/share/vocabulary.pb, on the twin_loops world).
service: {name: place}
place_recognition:
  vocabulary: ../../build/share/vocabulary.pb
  keyframe_every: 5
  # Memory management on repeated routes: a keyframe candidate is not added when a query since the
  # previous candidate verified a match (the place is already in the database); counted as
  # keyframes.skipped_revisit. The database grows with the area covered, not with the laps driven.
  skip_revisit_keyframes: true
  # Persistent state: a snapshot of the database plus a journal of every keyframe added since
  # (common/place store.hpp). A relative state_dir lies inside the run's state folder $DVSLAM_STATE_DIR,
  # which dvslam-launch sets to <--out folder>/state (emptied at launch unless --resume; --state-dir
  # chooses another folder, --no-state none): here out/<deployment>/state/place/, next to the
  # estimators' checkpoints. Without $DVSLAM_STATE_DIR (a service started by hand, --no-state) the
  # database is kept in memory only; an absolute state_dir is used as given. A restart — by the launcher
  # after a crash, or `dvslam-launch --resume` — resumes the map: the newest valid snapshot plus the
  # journal's valid prefix (a crash loses at most the keyframe being written).
  state_dir: place
  snapshot_every: 200     # a new snapshot once the journal holds this many keyframes ...
  snapshot_growth: 1.0    # ... and at least this fraction of the last snapshot (geometric: 200, 400, 800, ...)
  compaction_step: 4      # keyframes written into a running snapshot per frame (it never blocks the loop)
  keep_snapshots: 2       # the previous snapshot (+ its journal) is the fallback if the newest is damaged
  journal_sync: true      # fdatasync each keyframe record (~0.36 MB): survives a power loss too
  snapshot_on_shutdown: false  # the journal is complete; rewriting ~0.36 MB/keyframe could outlast stop_timeout_s

# estimator: seif on the live streams, publishing rt/dvslam/seif/{pose,map,diagnostics}.
service: {name: estimator-seif}
estimator:
  filter: seif
  instance: seif
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 100   # an exact map recovery (sparse Cholesky) per publication
  # Tracks from a real front-end contain wrong associations: gate known-id updates with the χ² test
  # (the paper's oracle-id simulation does not need it).
  common: {gate_known_ids: true}
  # The SEIF's step cost is set mostly by the observations and new landmarks per frame:
  # the front-end's ~60 observations and 20 new tracks per frame cost 270 ms per step offline on the
  # default world; 20 observations and 4 new landmarks, 4 ms (dvslam-sim --world office_loop).
  pipeline: {max_observations: 20, max_new_landmarks: 4}

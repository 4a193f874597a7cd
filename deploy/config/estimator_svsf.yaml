# estimator: svsf on the live streams, publishing rt/dvslam/svsf/{pose,map,diagnostics}.
service: {name: estimator-svsf}
estimator:
  filter: svsf
  instance: svsf
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 20
  # Tracks from a real front-end contain wrong associations: gate known-id updates with the χ² test
  # (the paper's oracle-id simulation does not need it).
  common: {gate_known_ids: true}
  filter_options: {pinv: covariance, gamma: 0.8}
  # The map at shutdown, beside the checkpoints: <state dir>/<instance>.map (dvslam-map info FILE).
  map: {save_on_exit: true}

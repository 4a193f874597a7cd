# estimator: ekf, monocular (deploy/mono.yaml): pixel observations of the monocular front-end
# (feature_frontend.mono), inverse-depth landmarks (§4.2) in the camera of the first frame. Otherwise as
# estimator_ekf.yaml.
service: {name: estimator-ekf}
estimator:
  filter: ekf
  instance: ekf
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 20
  # Tracks from a real front-end contain wrong associations: gate known-id updates with the χ² test
  # (the paper's oracle-id simulation does not need it).
  common: {gate_known_ids: true}
  pipeline: {observation: mono_pixel}
  # The map at shutdown, beside the checkpoints: <state dir>/<instance>.map (dvslam-map info FILE).
  map: {save_on_exit: true}

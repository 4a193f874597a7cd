# estimator: asvsf, monocular (deploy/mono.yaml): pixel observations of the monocular front-end
# (feature_frontend.mono), inverse-depth landmarks (§4.2) in the camera of the first frame. Otherwise as
# estimator_asvsf.yaml.
service: {name: estimator-asvsf}
estimator:
  filter: asvsf
  instance: asvsf
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 20
  # Tracks from a real front-end contain wrong associations: gate known-id updates with the χ² test
  # (the paper's oracle-id simulation does not need it).
  common: {gate_known_ids: true}
  # On live features the basic pseudo-inverse H⁺ spreads each correction evenly over pose and landmark
  # and drifts (1.4 m RMSE over 100 s in our runs); the covariance-weighted H⁺_P (ALGORITHMS.md §5.2
  # [choice]) with a longer error memory γ tracks like the EKF (0.05-0.08 m).
  filter_options: {pinv: covariance, gamma: 0.8}
  pipeline: {observation: mono_pixel}
  # The map at shutdown, beside the checkpoints: <state dir>/<instance>.map (dvslam-map info FILE).
  map: {save_on_exit: true}

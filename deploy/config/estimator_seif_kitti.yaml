# estimator: seif on a KITTI sequence without wheel odometry (pipeline.odometry: visual). W is the robot
# frame of the first frame, where camera_capture's ground truth starts too, so the start pose is 0.
service: {name: estimator-seif}
estimator:
  filter: seif
  instance: seif
  initial_pose: [0, 0, 0]
  initial_sigma: [0.001, 0.001, 0.0001]
  map_every: 10
  use_place_matches: false
  common: {gate_known_ids: true}
  pipeline: {odometry: visual, tilt_sigma_rad: 0.005, landmark_drift: 1, max_observations: 20, max_new_landmarks: 4, max_active_landmarks: 300}
  # As the demo's SEIF (deploy/config/estimator_seif.yaml): the Markov-blanket pose covariance and the
  # archiving window keep its step at about a millisecond; the exact recovery of the library default
  # fell behind the camera live (0.5 s a frame at 1500 landmarks).
  # PR's sparsification with A = 15, no per-observation refinement and no landmark drift in information
  # form (landmark_noise), as the demo's SEIF: the library defaults (A = 30, coordinate, the drift) are
  # for consistency, and their cost live is not affordable yet (see estimator_seif.yaml).
  filter_options: {landmark_noise: false, pose_covariance: blanket, archiving: true, sparsification: pr, max_active: 15, refine: none}

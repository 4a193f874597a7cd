# estimator: ekf on a KITTI raw drive with the GPS/INS as wheel odometry (odometry_bridge kitti_oxts); a
# frame the odometry does not cover (a dropout: odometry_bridge dropout_s) is predicted by the visual
# motion, and the odometry is re-anchored when it returns.
service: {name: estimator-ekf}
estimator:
  filter: ekf
  instance: ekf
  initial_pose: [0, 0, 0]
  initial_sigma: [0.001, 0.001, 0.0001]
  map_every: 10
  use_place_matches: false
  common: {gate_known_ids: true}
  pipeline: {odometry: wheel, visual_fallback: true, tilt_sigma_rad: 0.005, landmark_drift: 1}   # as dvslam-sim on kitti:

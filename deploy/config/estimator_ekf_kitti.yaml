# estimator: ekf on a KITTI sequence without wheel odometry (pipeline.odometry: visual). W is the robot
# frame of the first frame, where camera_capture's ground truth starts too, so the start pose is 0.
service: {name: estimator-ekf}
estimator:
  filter: ekf
  instance: ekf
  initial_pose: [0, 0, 0]
  initial_sigma: [0.001, 0.001, 0.0001]
  map_every: 10
  use_place_matches: false
  common: {gate_known_ids: true}
  pipeline: {odometry: visual, tilt_sigma_rad: 0.005, landmark_drift: 1}   # as dvslam-sim on kitti: (road_pipeline_options)

# estimator: asvsf on the live streams, publishing rt/dvslam/asvsf/{pose,map,diagnostics}.
service: {name: estimator-asvsf}
estimator:
  filter: asvsf
  instance: asvsf
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 20

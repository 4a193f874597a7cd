# estimator: svsf on the live streams, publishing rt/dvslam/svsf/{pose,map,diagnostics}.
service: {name: estimator-svsf}
estimator:
  filter: svsf
  instance: svsf
  initial_pose_from_ground_truth: true   # evaluation convention: start at the true initial pose
  map_every: 20

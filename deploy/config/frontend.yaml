# feature_frontend: calibration from the camera_info topics; the left camera's pose on the robot from
# the camera's rt/dvslam/camera/extrinsics (T_B_L_from: camera, the default; a camera that does not
# publish it: T_B_L_from: config with T_B_L: [12 numbers]).
service: {name: frontend}
feature_frontend:
  calibration: camera_info
  queue_depth: 2

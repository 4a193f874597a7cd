# feature_frontend for a KITTI camera without wheel odometry (deploy/kitti.yaml): calibration from
# camera_info, the mounting from the camera's extrinsics topic, the tracking prediction from the
# front-end's own constant-velocity prior (no odometry is read); the visual odometry on
# rt/dvslam/visual_odom. With odometry: frontend_kitti_oxts.yaml.
service: {name: frontend}
feature_frontend:
  calibration: camera_info
  T_B_L_from: camera
  motion_prior: visual
  publish_visual_odom: true
  queue_depth: 2

# feature_frontend for a KITTI camera with the GPS/INS as wheel odometry (deploy/kitti-oxts.yaml):
# calibration from camera_info, the mounting from the camera's extrinsics topic, the tracking
# prediction from the odometry where it covers a pair, else (a dropout) from the front-end's own
# constant-velocity prior; the visual odometry on rt/dvslam/visual_odom.
service: {name: frontend}
feature_frontend:
  calibration: camera_info
  T_B_L_from: camera
  motion_prior: auto
  publish_visual_odom: true
  queue_depth: 2
  # With odometry at the camera's 10 Hz (kitti-oxts) the sample that covers a pair comes up to 0.1 s
  # after it: wait that long and a little (no odometry at all: no wait, see motion_prior).
  max_odometry_wait_s: 0.25

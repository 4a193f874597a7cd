# feature_frontend, monocular (deploy/mono.yaml): the left images only; features carry their rectified
# pixel and no stereo point (frames with baseline 0) for the estimators' inverse-depth landmarks (§4.2).
# Calibration from the left camera_info; the left camera's pose on the robot from the camera's extrinsics.
service: {name: frontend}
feature_frontend:
  calibration: camera_info
  queue_depth: 2
  mono: true

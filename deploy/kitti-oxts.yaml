# deploy/kitti.yaml with the KITTI raw layout's GPS/INS speed and yaw rate as the robot's wheel odometry
# (odometry_bridge source: kitti_oxts, with the errors of a car's odometry added); the estimators predict
# with it and fall back to the visual motion where it drops out (pipeline.visual_fallback).
#   dvslam-launch deploy/kitti-oxts.yaml --out out/kitti-oxts
#   ./dvslam demo --sequence kitti:DIR --odometry oxts
deployment:
  name: kitti-oxts
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf_kitti_oxts.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend_kitti_oxts.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_kitti_oxts.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_kitti.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 5

# deploy/kitti-oxts.yaml (a KITTI raw drive with its GPS/INS as wheel odometry) with DDS Security: see
# deploy/secure/local.yaml for what it enforces and how the material is made.
#   DVSLAM_SEQUENCE_DIR=DIR dvslam-launch deploy/secure/kitti-oxts.yaml --out OUT
deployment:
  name: kitti-oxts-secure
  transport: {profile: dvslam_local, security_dir: ../../out/security}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: ../config/estimator_ekf_kitti_oxts.yaml, restart: on-failure, security_identity: estimator_ekf}
  - {name: frontend, program: dvslam-feature-frontend, config: ../config/frontend_kitti_oxts.yaml, restart: on-failure, security_identity: feature_frontend}
  - {name: odometry, program: dvslam-odometry-bridge, config: ../config/odometry_kitti_oxts.yaml, role: source, security_identity: odometry_bridge}
  - {name: camera, program: dvslam-camera-capture, config: ../config/camera_kitti.yaml, role: source, security_identity: camera_capture}
evaluator:
  enabled: true
  estimators: [ekf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 5

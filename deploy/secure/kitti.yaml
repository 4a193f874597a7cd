# deploy/kitti.yaml (a real KITTI sequence, visual-only) with DDS Security: see deploy/secure/local.yaml
# for what it enforces and how the material is made (deploy/security/make_security.sh out/security).
#   DVSLAM_SEQUENCE_DIR=DIR dvslam-launch deploy/secure/kitti.yaml --out OUT
deployment:
  name: kitti-secure
  transport: {profile: dvslam_local, security_dir: ../../out/security}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: ../config/estimator_ekf_kitti.yaml, restart: on-failure, security_identity: estimator_ekf}
  - {name: estimator-seif, program: dvslam-estimator, config: ../config/estimator_seif_kitti.yaml, restart: on-failure, security_identity: estimator_seif}
  - {name: estimator-asvsf, program: dvslam-estimator, config: ../config/estimator_asvsf_kitti.yaml, restart: on-failure, security_identity: estimator_asvsf}
  - {name: frontend, program: dvslam-feature-frontend, config: ../config/frontend_kitti.yaml, restart: on-failure, security_identity: feature_frontend}
  - {name: camera, program: dvslam-camera-capture, config: ../config/camera_kitti.yaml, role: source, security_identity: camera_capture}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 5

# The monocular deployment (deploy/mono.yaml) with DDS Security: every service and the launcher's
# evaluator authenticate with their own certificate (PKI-DH), may only publish/subscribe the topics of
# their signed permissions (Access-Permissions) and encrypt discovery and payloads (AES-GCM-GMAC).
# The material is generated, never committed:
#   deploy/security/make_security.sh out/security      (or ./dvslam demo --secure, which does it)
#   dvslam-launch deploy/secure/mono.yaml
# security_dir is relative to this file (out/security of the checkout); DVSLAM_SECURITY_DIR overrides it.
# Secure participants never use shared memory (common/transport: over SHM, Fast DDS 2.9 handshakes
# stalled for good between some pairs, silently cutting every topic between them); each service's
# status counts peers whose authentication never completed (transport.unauthenticated).
deployment:
  name: mono-secure
  transport: {profile: dvslam_local, security_dir: ../../out/security}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: ../config/estimator_ekf_mono.yaml, restart: on-failure, security_identity: estimator_ekf}
  - {name: estimator-seif, program: dvslam-estimator, config: ../config/estimator_seif_mono.yaml, restart: on-failure, security_identity: estimator_seif}
  - {name: estimator-asvsf, program: dvslam-estimator, config: ../config/estimator_asvsf_mono.yaml, restart: on-failure, security_identity: estimator_asvsf}
  - {name: frontend, program: dvslam-feature-frontend, config: ../config/frontend_mono.yaml, restart: on-failure, security_identity: feature_frontend}
  - {name: odometry, program: dvslam-odometry-bridge, config: ../config/odometry_synthetic.yaml, role: source, security_identity: odometry_bridge}
  - {name: camera, program: dvslam-camera-capture, config: ../config/camera_synthetic.yaml, role: source, security_identity: camera_capture}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

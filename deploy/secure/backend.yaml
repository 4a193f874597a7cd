# The backend of the split deployment (deploy/backend.yaml) with DDS Security: front-end, place
# recognition, three estimators and the evaluator, each with its own identity (see robot.yaml):
#   backend$ DVSLAM_SECURITY_DIR=/etc/dvslam/security dvslam-launch deploy/secure/backend.yaml
# Secure participants never use shared memory (common/transport: over SHM, Fast DDS 2.9 handshakes
# stalled for good between some pairs, silently cutting every topic between them); each service's
# status counts peers whose authentication never completed (transport.unauthenticated).
deployment:
  name: backend-secure
  transport: {profile: dvslam_udp, security_dir: ../../out/security}
  startup_delay_s: 2
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: ../config/estimator_ekf.yaml, restart: on-failure, security_identity: estimator_ekf}
  - {name: estimator-seif, program: dvslam-estimator, config: ../config/estimator_seif.yaml, restart: on-failure, security_identity: estimator_seif}
  - {name: estimator-asvsf, program: dvslam-estimator, config: ../config/estimator_asvsf.yaml, restart: on-failure, security_identity: estimator_asvsf}
  - {name: place, program: dvslam-place-recognition, config: ../config/place.yaml, restart: on-failure, security_identity: place_recognition}
  - {name: frontend, program: dvslam-feature-frontend, config: ../config/frontend.yaml, restart: on-failure, security_identity: feature_frontend}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

# The no-multicast backend (deploy/backend-ds.yaml) with DDS Security. Fast DDS 2.9's Discovery
# Server cannot take part in authentication (its secure clients never match and abort on an
# assertion; secure Discovery Server support arrived in Fast DDS 2.10), so the secure variant replaces
# it with unicast discovery: every participant announces itself to the listed peers (and 127.0.0.1).
# Set the robot's address here or with DVSLAM_PEERS, and start the robot with the backend's:
#   backend$ DVSLAM_PEERS=<robot ip>   DVSLAM_SECURITY_DIR=/etc/dvslam/security dvslam-launch deploy/secure/backend-ds.yaml
#   robot$   DVSLAM_PEERS=<backend ip> DVSLAM_SECURITY_DIR=/etc/dvslam/security dvslam-launch deploy/secure/robot.yaml
# 192.0.2.20 is a documentation address (RFC 5737): a placeholder that never answers.
# Secure participants never use shared memory (common/transport: over SHM, Fast DDS 2.9 handshakes
# stalled for good between some pairs, silently cutting every topic between them); each service's
# status counts peers whose authentication never completed (transport.unauthenticated).
deployment:
  name: backend-ds-secure
  transport: {profile: dvslam_udp, peers: "192.0.2.20", security_dir: ../../out/security}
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

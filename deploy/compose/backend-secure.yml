# backend.yml with DDS Security: one container per backend program, each with its own identity,
# host networking and multicast discovery with the robot (robot-secure.yml). Fast DDS 2.9's
# Discovery Server cannot authenticate participants, so the secure backend has no Discovery Server
# (README "Deploying securely"). Copy the backend's subset of the generated material, then:
#   DVSLAM_SECURITY_HOST_DIR=/etc/dvslam/security docker-compose -f deploy/compose/backend-secure.yml up
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  volumes:
    - dvslam-data:/data
    - ${DVSLAM_SECURITY_HOST_DIR:-../../out/security}:/opt/dvslam/security:ro
x-env: &env
  DVSLAM_TRANSPORT_PROFILE: dvslam_udp
  DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
  DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
  DVSLAM_SECURITY_DIR: /opt/dvslam/security
  DVSLAM_STATE_DIR: /data/state

services:
  place:
    <<: *dvslam
    environment: {<<: *env, DVSLAM_SECURITY_IDENTITY: place_recognition}
    command: [dvslam-place-recognition, --config, deploy/config/place.yaml, --name, place]
  frontend:
    <<: *dvslam
    environment: {<<: *env, DVSLAM_SECURITY_IDENTITY: feature_frontend}
    command: [dvslam-feature-frontend, --config, deploy/config/frontend.yaml, --name, frontend]
  estimator-ekf:
    <<: *dvslam
    environment: {<<: *env, DVSLAM_SECURITY_IDENTITY: estimator_ekf}
    command: [dvslam-estimator, --config, deploy/config/estimator_ekf.yaml, --name, estimator-ekf]
  estimator-seif:
    <<: *dvslam
    environment: {<<: *env, DVSLAM_SECURITY_IDENTITY: estimator_seif}
    command: [dvslam-estimator, --config, deploy/config/estimator_seif.yaml, --name, estimator-seif]
  estimator-asvsf:
    <<: *dvslam
    environment: {<<: *env, DVSLAM_SECURITY_IDENTITY: estimator_asvsf}
    command: [dvslam-estimator, --config, deploy/config/estimator_asvsf.yaml, --name, estimator-asvsf]

volumes:
  dvslam-data: {}

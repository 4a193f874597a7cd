# single-host.yml with DDS Security: every container authenticates with its own certificate, is
# limited to the topics of its signed permissions and encrypts discovery and payloads. The material is
# generated on the host (never baked into the image) and mounted read-only:
#   deploy/security/make_security.sh out/security        # once, from the repository root
#   docker-compose -f deploy/compose/single-host-secure.yml up
# DVSLAM_SECURITY_HOST_DIR selects another host folder (default out/security of this checkout).
# As in single-host.yml the environment is the deployment's transport and wins over the deployment file
# the drivers' launcher runs (deploy/secure/robot.yaml: dvslam_udp); secure participants never use
# shared memory, so everything crosses UDP on 127.0.0.1, encrypted.
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  volumes:
    - dvslam-data:/data
    - ${DVSLAM_SECURITY_HOST_DIR:-../../out/security}:/opt/dvslam/security:ro
x-env: &env
  DVSLAM_TRANSPORT_PROFILE: dvslam_local
  DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
  DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
  DVSLAM_SECURITY_DIR: /opt/dvslam/security
  DVSLAM_STATE_DIR: /data/state

services:
  # The drivers' launcher gives each driver its identity (deploy/secure/robot.yaml).
  drivers:
    <<: *dvslam
    environment: {<<: *env}
    command: [dvslam-launch, deploy/secure/robot.yaml, --out, /data/out/robot]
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

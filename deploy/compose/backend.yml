# The backend host of the split deployment with a Fast DDS Discovery Server (no multicast needed, e.g.
# Wi-Fi, a cloud VPC): the server listens on UDP 11811 of every interface of this host; every
# participant, here and on the robot (deploy/compose/robot.yml), is its client. Host networking: the
# participants announce the host's addresses, which the robot reaches.
#   docker-compose -f deploy/compose/backend.yml up
# The environment below is the deployment's transport (it wins over a deployment file's; README
# "Configuration"); robot.yml sets the same profile. DVSLAM_DOMAIN_ID from the shell: the DDS domain.
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  restart: on-failure
  depends_on: [discovery]
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_wifi
    DVSLAM_DISCOVERY_SERVER: "127.0.0.1:11811"
    DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
    DVSLAM_STATE_DIR: /data/state
  volumes:
    - dvslam-data:/data

services:
  discovery:
    image: dvslam:latest
    network_mode: host
    restart: always
    command: [fast-discovery-server, -i, "0", -p, "11811"]
  place:
    <<: *dvslam
    command: [dvslam-place-recognition, --config, deploy/config/place.yaml, --name, place]
  frontend:
    <<: *dvslam
    command: [dvslam-feature-frontend, --config, deploy/config/frontend.yaml, --name, frontend]
  estimator-ekf:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_ekf.yaml, --name, estimator-ekf]
  estimator-seif:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_seif.yaml, --name, estimator-seif]
  estimator-asvsf:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_asvsf.yaml, --name, estimator-asvsf]

volumes:
  dvslam-data: {}

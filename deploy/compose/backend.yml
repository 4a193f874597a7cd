# The backend host of the split deployment with a Fast DDS Discovery Server (no multicast needed, e.g.
# across a docker network, a cloud VPC or Wi-Fi): the server listens on UDP 11811; every participant,
# here and on the robot (deploy/compose/robot.yml), is its client.
#   docker-compose -f deploy/compose/backend.yml up
x-dvslam: &dvslam
  image: dvslam:latest
  restart: on-failure
  networks: [dvslam]
  depends_on: [discovery]
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_wifi
    DVSLAM_DISCOVERY_SERVER: "discovery:11811"
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
  volumes:
    - dvslam-data:/data

services:
  discovery:
    image: dvslam:latest
    restart: always
    networks: [dvslam]
    ports: ["11811:11811/udp"]
    command: [fastdds, discovery, -i, "0", -p, "11811"]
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

networks:
  dvslam: {}
volumes:
  dvslam-data: {}

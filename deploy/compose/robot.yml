# The robot host of the split deployment: only the drivers, clients of the backend's Discovery Server
# (deploy/compose/backend.yml). Either side may start first.
#   DVSLAM_BACKEND=<backend ip> docker-compose -f deploy/compose/robot.yml up
# The environment below is the deployment's transport and it wins over the launcher's deployment file
# (deploy/robot.yaml; README "Configuration"): the same profile as the backend's containers.
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  restart: on-failure
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_wifi
    DVSLAM_DISCOVERY_SERVER: "${DVSLAM_BACKEND:?set DVSLAM_BACKEND to the backend's IPv4 address}:11811"
    DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml

services:
  # The two synthetic drivers run under one launcher so that their stamps share one time base
  # (DVSLAM_EPOCH_WALL_NS); real drivers (v4l2 camera, UDP wheel odometry) stamp with the host clock.
  drivers:
    <<: *dvslam
    command: [dvslam-launch, deploy/robot.yaml, --out, /data/out/robot]
    volumes:
      - dvslam-robot:/data

volumes:
  dvslam-robot: {}

# The robot host of the split deployment: only the drivers, clients of the backend's Discovery Server.
#   DVSLAM_BACKEND=<backend host or ip> docker-compose -f deploy/compose/robot.yml up
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_wifi
    DVSLAM_DISCOVERY_SERVER: "${DVSLAM_BACKEND:?set DVSLAM_BACKEND to the backend's address}:11811"
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml

services:
  # The two synthetic drivers run under one launcher so that their stamps share one time base
  # (DVSLAM_EPOCH_WALL_NS); real drivers (v4l2 camera, UDP wheel odometry) stamp with the host clock.
  drivers:
    <<: *dvslam
    command: [dvslam-launch, deploy/robot.yaml, --out, /data/out/robot]

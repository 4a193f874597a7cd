# robot.yml with DDS Security: the drivers (camera_capture, odometry_bridge identities) under one
# launcher, host networking, multicast discovery (the Discovery Server of Fast DDS 2.9 cannot
# authenticate; see README "Deploying securely"). Copy the robot's subset of the generated material to
# the robot (README), then:
#   DVSLAM_SECURITY_HOST_DIR=/etc/dvslam/security docker-compose -f deploy/compose/robot-secure.yml up
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_udp
    DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
    DVSLAM_SECURITY_DIR: /opt/dvslam/security
  volumes:
    - ${DVSLAM_SECURITY_HOST_DIR:-../../out/security}:/opt/dvslam/security:ro

services:
  drivers:
    <<: *dvslam
    command: [dvslam-launch, deploy/secure/robot.yaml, --out, /data/out/robot]

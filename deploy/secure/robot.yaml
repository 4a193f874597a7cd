# The robot of the split deployment (deploy/robot.yaml) with DDS Security. The robot needs only its
# two identities (camera_capture, odometry_bridge) plus the CA certificates and governance; see
# README "Deploying securely" for copying a per-host subset of the generated folder:
#   robot$   DVSLAM_SECURITY_DIR=/etc/dvslam/security dvslam-launch deploy/secure/robot.yaml
#   backend$ DVSLAM_SECURITY_DIR=/etc/dvslam/security dvslam-launch deploy/secure/backend.yaml
# Both hosts must hold material from the SAME CA (generate once, copy). Multicast discovery; without
# multicast see deploy/secure/backend-ds.yaml.
# Secure participants never use shared memory (common/transport: over SHM, Fast DDS 2.9 handshakes
# stalled for good between some pairs, silently cutting every topic between them); each service's
# status counts peers whose authentication never completed (transport.unauthenticated).
deployment:
  name: robot-secure
  transport: {profile: dvslam_udp, security_dir: ../../out/security}
  startup_delay_s: 1
  stop_timeout_s: 10
services:
  - {name: odometry, program: dvslam-odometry-bridge, config: ../config/odometry_synthetic.yaml, role: source, restart: on-failure, security_identity: odometry_bridge}
  - {name: camera, program: dvslam-camera-capture, config: ../config/camera_synthetic.yaml, role: source, restart: on-failure, security_identity: camera_capture}

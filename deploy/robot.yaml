# The robot of the split deployment: only the drivers (stereo camera + wheel odometry). Everything
# else runs on the backend (deploy/backend.yaml), reached over DDS on the robot's network.
#   robot$   dvslam-launch deploy/robot.yaml
#   backend$ dvslam-launch deploy/backend.yaml
# UDP with multicast discovery by default (no shared memory: the two hosts share nothing). Where the
# network has no multicast (Wi-Fi, docker, cloud) run the backend's Discovery Server variant
# (deploy/backend-ds.yaml) and start the robot with
#   DVSLAM_DISCOVERY_SERVER=<backend ip>:11811 dvslam-launch deploy/robot.yaml
deployment:
  name: robot
  transport: {profile: dvslam_wifi}
  startup_delay_s: 1
  stop_timeout_s: 10
services:
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic.yaml, role: source, restart: on-failure}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic.yaml, role: source, restart: on-failure}

# The backend with a Fast DDS Discovery Server (no multicast needed): the server runs here on UDP port
# 11811 of every interface, and every participant of both hosts is its client:
#   backend$ dvslam-launch deploy/backend-ds.yaml
#   robot$   DVSLAM_DISCOVERY_SERVER=<backend ip>:11811 dvslam-launch deploy/robot.yaml
deployment:
  name: backend-ds
  transport: {profile: dvslam_wifi, discovery_server: "127.0.0.1:11811"}
  startup_delay_s: 2
  stop_timeout_s: 10
services:
  - {name: discovery-server, program: fastdds, args: [discovery, -i, "0", -p, "11811"], service_args: false, restart: always}
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf.yaml, restart: on-failure, start_delay_s: 1}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif.yaml, restart: on-failure, start_delay_s: 1}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf.yaml, restart: on-failure, start_delay_s: 1}
  - {name: place, program: dvslam-place-recognition, config: config/place.yaml, restart: on-failure, start_delay_s: 1}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml, restart: on-failure, start_delay_s: 1}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

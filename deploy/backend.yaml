# The backend of the split deployment: front-end, place recognition and three estimators side by side,
# plus the evaluator (poses against the robot's ground truth). Start it before or after the robot:
# discovery finds the robot's writers either way (multicast; see backend-ds.yaml without multicast).
deployment:
  name: backend
  transport: {profile: dvslam_wifi}
  startup_delay_s: 2
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf.yaml, restart: on-failure}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif.yaml, restart: on-failure}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf.yaml, restart: on-failure}
  - {name: place, program: dvslam-place-recognition, config: config/place.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml, restart: on-failure}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

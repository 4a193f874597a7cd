# The local deployment: every service on one host (shared memory + UDP on 127.0.0.1), supervised by
# dvslam-launch; the evaluator compares each estimator's poses with the ground truth. `./dvslam demo`
# runs it on the embedded synthetic world for two laps (the camera source ends after the route).
deployment:
  name: local
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf.yaml, restart: on-failure}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif.yaml, restart: on-failure}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf.yaml, restart: on-failure}
  - {name: place, program: dvslam-place-recognition, config: config/place.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

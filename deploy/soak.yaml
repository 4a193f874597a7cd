# The soak deployment (bench/bench_soak.sh): the local deployment (deploy/local.yaml: every service on
# one host, the same service configs) with sources that drive 12 laps of the synthetic world (≈ 15 min)
# instead of two, so that a run of any length up to that is stopped with `dvslam-launch --duration`.
deployment:
  name: soak
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 20
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf.yaml, restart: on-failure}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif.yaml, restart: on-failure}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf.yaml, restart: on-failure}
  - {name: place, program: dvslam-place-recognition, config: config/place.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic_soak.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic_soak.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 30

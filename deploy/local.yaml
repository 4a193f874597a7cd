# The local deployment: every service on one host (shared memory + UDP on 127.0.0.1), supervised by
# dvslam-launch; the evaluator compares each estimator's poses with the ground truth.
deployment:
  name: local
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf.yaml}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf.yaml}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

# The monocular local deployment (issue 19, `./dvslam demo --mono`): every service on one host, as
# local.yaml, but the front-end reads only the left images (feature_frontend.mono) and the estimators
# run the thesis's monocular SLAM: pixel observations, inverse-depth landmarks (§4.2) converted to XYZ
# once linear, in the camera the frames carry. The wheel odometry gives the scale. The place database
# needs stereo points for its geometric check, so there are no loop closures here.
deployment:
  name: mono
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf_mono.yaml, restart: on-failure}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif_mono.yaml, restart: on-failure}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf_mono.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend_mono.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

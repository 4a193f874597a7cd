# Localize in a saved map (issue 20): the drivers and the front-end of the local deployment, and one
# estimator that starts in the map of an earlier session (config/estimator_localize.yaml: by default
# the demo's EKF map, out/demo/state/ekf.map) without an initial pose. Run `./dvslam demo` first, then
#   build/bin/dvslam-launch deploy/localize.yaml --duration 60 --out out/localize
deployment:
  name: localize
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-loc, program: dvslam-estimator, config: config/estimator_localize.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend.yaml, restart: on-failure}
  - {name: odometry, program: dvslam-odometry-bridge, config: config/odometry_synthetic.yaml, role: source}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_synthetic.yaml, role: source}
evaluator:
  enabled: true
  estimators: [loc]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

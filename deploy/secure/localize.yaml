# The localize deployment (deploy/localize.yaml: an estimator started in a saved map) with DDS
# Security: every service and the launcher's evaluator authenticate with their own certificate
# (PKI-DH), may only publish/subscribe the topics of their signed permissions and encrypt discovery and
# payloads. The estimator instance `loc` has no identity of its own: it uses the generic `estimator`
# one (any instance's pose/map/diagnostics, not the ground truth). The material is generated, never
# committed:
#   deploy/security/make_security.sh out/security      (or ./dvslam demo --secure, which does it)
#   dvslam-launch deploy/secure/localize.yaml
# security_dir is relative to this file (out/security of the checkout); DVSLAM_SECURITY_DIR overrides it.
deployment:
  name: localize-secure
  transport: {profile: dvslam_local, security_dir: ../../out/security}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-loc, program: dvslam-estimator, config: ../config/estimator_localize.yaml, restart: on-failure, security_identity: estimator}
  - {name: frontend, program: dvslam-feature-frontend, config: ../config/frontend.yaml, restart: on-failure, security_identity: feature_frontend}
  - {name: odometry, program: dvslam-odometry-bridge, config: ../config/odometry_synthetic.yaml, role: source, security_identity: odometry_bridge}
  - {name: camera, program: dvslam-camera-capture, config: ../config/camera_synthetic.yaml, role: source, security_identity: camera_capture}
evaluator:
  enabled: true
  estimators: [loc]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 10

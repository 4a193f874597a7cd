# A real KITTI sequence through the distributed services, visual-only (no wheel odometry): camera_capture
# replays the stereo pairs at their own 10 Hz and publishes the camera's mounting (the road plane of the
# first pair) and the ground truth; the front-end tracks with its own motion prior; the estimators
# predict with the visual motion of the tracks they do not update with (pipeline.odometry: visual).
#   dvslam-launch deploy/kitti.yaml --out out/kitti                     # kitti_raw_0005_stereo
#   DVSLAM_SEQUENCE_DIR=DIR dvslam-launch deploy/kitti.yaml --out OUT   # any KITTI odometry/raw folder
#   ./dvslam demo --sequence kitti:DIR                                  # the same, with the summary
# With the raw layout's GPS/INS as wheel odometry: deploy/kitti-oxts.yaml.
deployment:
  name: kitti
  transport: {profile: dvslam_local}
  startup_delay_s: 3
  stop_timeout_s: 10
services:
  - {name: estimator-ekf, program: dvslam-estimator, config: config/estimator_ekf_kitti.yaml, restart: on-failure}
  - {name: estimator-seif, program: dvslam-estimator, config: config/estimator_seif_kitti.yaml, restart: on-failure}
  - {name: estimator-asvsf, program: dvslam-estimator, config: config/estimator_asvsf_kitti.yaml, restart: on-failure}
  - {name: frontend, program: dvslam-feature-frontend, config: config/frontend_kitti.yaml, restart: on-failure}
  - {name: camera, program: dvslam-camera-capture, config: config/camera_kitti.yaml, role: source}
evaluator:
  enabled: true
  estimators: [ekf, seif, asvsf]
  camera_service: camera
  frontend_service: frontend
  drain_s: 3
  progress_period_s: 5

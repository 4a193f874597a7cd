# Every service on one host, one container per service, sharing the host's network and IPC namespace
# (so Fast DDS keeps its shared-memory transport and multicast discovery).
#   docker build -f docker/Dockerfile -t dvslam .
#   docker-compose -f deploy/compose/single-host.yml up
# Each backend program runs in its own container (restart: on-failure instead of the launcher's
# supervision); the evaluation of a whole run is `dvslam-launch deploy/local.yaml` in one container.
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_local
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
  volumes:
    - dvslam-data:/data

services:
  # The two synthetic drivers run under one launcher so that their stamps share one time base
  # (DVSLAM_EPOCH_WALL_NS); real drivers (v4l2 camera, UDP wheel odometry) stamp with the host clock.
  drivers:
    <<: *dvslam
    command: [dvslam-launch, deploy/robot.yaml, --out, /data/out/robot]
  place:
    <<: *dvslam
    command: [dvslam-place-recognition, --config, deploy/config/place.yaml, --name, place]
  frontend:
    <<: *dvslam
    command: [dvslam-feature-frontend, --config, deploy/config/frontend.yaml, --name, frontend]
  estimator-ekf:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_ekf.yaml, --name, estimator-ekf]
  estimator-seif:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_seif.yaml, --name, estimator-seif]
  estimator-asvsf:
    <<: *dvslam
    command: [dvslam-estimator, --config, deploy/config/estimator_asvsf.yaml, --name, estimator-asvsf]

volumes:
  dvslam-data: {}

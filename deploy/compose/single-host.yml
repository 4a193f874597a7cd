# Every service on one host, one container per service, sharing the host's network and IPC namespace
# (so Fast DDS keeps its shared-memory transport).
#   docker build -f docker/Dockerfile -t dvslam .
#   docker-compose -f deploy/compose/single-host.yml up
#   docker-compose -f deploy/compose/single-host.yml down -v   # a fresh run: also removes the checkpoints
# The environment below is the deployment's transport and it wins over a deployment file's (README
# "Configuration"): the drivers' launcher runs deploy/robot.yaml, whose dvslam_wifi is meant for a
# robot on its own host, with dvslam_local like every other container. DVSLAM_DOMAIN_ID from the
# calling shell selects the DDS domain (default 0).
# Each backend program runs in its own container (restart: on-failure instead of the launcher's
# supervision); an estimator that crashed resumes from its checkpoint in the volume (/data/state).
# The evaluation of a whole run is the image's default command (`docker run dvslam`: the demo).
x-dvslam: &dvslam
  image: dvslam:latest
  network_mode: host
  ipc: host
  restart: on-failure
  environment:
    DVSLAM_TRANSPORT_PROFILE: dvslam_local
    DVSLAM_DOMAIN_ID: ${DVSLAM_DOMAIN_ID:-0}
    DVSLAM_QOS_FILE: /opt/dvslam/deploy/qos.xml
    DVSLAM_STATE_DIR: /data/state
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

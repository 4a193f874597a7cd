# common/runtime — the services' logic without DDS (DESIGN.md "Services": thin services): the
# estimator session (start, resume, stale checkpoints, frame bookkeeping, its messages) and the
# front-end's stereo pairing. The services wire it to topics; the unit tests drive it directly.
dvslam_library(runtime
  SOURCES src/estimator_session.cpp src/frontend_session.cpp src/keyframe_policy.cpp src/localization_session.cpp src/map_extension.cpp
  PUBLIC dvslam::core dvslam::estimation dvslam::checkpoint dvslam::vision dvslam::localization)

# common/transport — the only library that includes the generated DDS types (DESIGN.md dependency rule).
dvslam_embed_text(${CMAKE_CURRENT_BINARY_DIR}/builtin_qos.cpp dvslam::transport kBuiltinQosXml
  ${PROJECT_SOURCE_DIR}/deploy/qos.xml)
dvslam_library(transport
  SOURCES
    src/participant.cpp
    src/pubsub.cpp
    src/status_reporter.cpp
    src/stream_watch.cpp
    src/wire.cpp
    ${CMAKE_CURRENT_BINARY_DIR}/builtin_qos.cpp
  PUBLIC dvslam::core dvslam::wire_types fastrtps fastcdr Threads::Threads)

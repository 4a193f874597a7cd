# Persisted schemas. Each file belongs to the module that writes it.
dvslam_protobuf(dvslam_proto
  PROTOS
    ${CMAKE_CURRENT_SOURCE_DIR}/envelope.proto
    ${CMAKE_CURRENT_SOURCE_DIR}/checkpoint.proto
    ${CMAKE_CURRENT_SOURCE_DIR}/place.proto
    ${CMAKE_CURRENT_SOURCE_DIR}/map.proto)
add_library(dvslam::proto ALIAS dvslam_proto)

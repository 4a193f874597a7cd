# System tests: several hosts in network namespaces, faults, security (label: system; need root).
add_executable(secure_peer secure_peer.cpp)
target_link_libraries(secure_peer PRIVATE dvslam::build_options dvslam::transport CLI11::CLI11)
set_target_properties(secure_peer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
dvslam_gtest(test_security
  SOURCES test_security.cpp
  LABELS system
  TIMEOUT 180
  RUN_SERIAL)
add_dependencies(test_security secure_peer)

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

# Shell-driven system tests (network namespaces; root).
function(dvslam_system_script name script)
  add_test(NAME ${name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${script})
  set_tests_properties(${name} PROPERTIES LABELS system RUN_SERIAL TRUE TIMEOUT 600 SKIP_RETURN_CODE 77
    ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()
dvslam_system_script(system.netns_discovery test_netns_discovery.sh)
dvslam_system_script(system.split_deployment test_split_deployment.sh)

add_executable(rogue_publisher rogue_publisher.cpp)
target_link_libraries(rogue_publisher PRIVATE dvslam::build_options dvslam::transport CLI11::CLI11)
set_target_properties(rogue_publisher PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
dvslam_system_script(system.rogue_publisher test_rogue_publisher.sh)
add_dependencies(test_security rogue_publisher)
dvslam_system_script(system.faults test_faults.sh)
add_executable(linkem linkem.cpp)
target_link_libraries(linkem PRIVATE dvslam::build_options CLI11::CLI11 Threads::Threads)
set_target_properties(linkem PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
# Secure hosts without multicast: unicast peers (deploy/secure/backend-ds.yaml), in network namespaces.
dvslam_system_script(system.secure_peers test_secure_peers.sh)

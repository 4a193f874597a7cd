# Integration tests: several processes on one host over DDS (label: integration).
add_executable(transport_peer transport_peer.cpp)
target_link_libraries(transport_peer PRIVATE dvslam::build_options dvslam::test_support dvslam::transport CLI11::CLI11)
set_target_properties(transport_peer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

dvslam_gtest(test_transport_two_process
  SOURCES test_transport_two_process.cpp
  LIBS dvslam::transport
  LABELS integration
  TIMEOUT 120)
add_dependencies(test_transport_two_process transport_peer)

dvslam_gtest(test_status_reporter
  SOURCES test_status_reporter.cpp
  LIBS dvslam::transport
  LABELS integration
  TIMEOUT 60)

add_executable(fake_service fake_service.cpp)
target_link_libraries(fake_service PRIVATE dvslam::build_options)
set_target_properties(fake_service PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
dvslam_gtest(test_launcher
  SOURCES test_launcher.cpp
  LIBS dvslam::launcher
  LABELS integration
  TIMEOUT 60)
add_dependencies(test_launcher fake_service)

# Deployment artefacts (compose files, deployment files, service configs, Dockerfile) are valid.
add_test(NAME integration.deploy_files COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_deploy_files.sh)
set_tests_properties(integration.deploy_files PROPERTIES LABELS integration TIMEOUT 300
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# The local deployment end to end (every service, evaluator, clean shutdown).
add_test(NAME integration.local_deployment COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_local_deployment.sh)
set_tests_properties(integration.local_deployment PROPERTIES LABELS integration TIMEOUT 300 RUN_SERIAL TRUE
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# issue 19: the monocular deployment (deploy/mono.yaml: the front-end in mono mode, inverse-depth
# estimators) end to end, the same checks.
add_test(NAME integration.mono_deployment COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_local_deployment.sh)
set_tests_properties(integration.mono_deployment PROPERTIES LABELS integration TIMEOUT 300 RUN_SERIAL TRUE
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR};DVSLAM_TEST_DEPLOYMENT=mono.yaml")

# issue #9: the place service recovers its database after kill -9 and on the next launch (~30 s)
add_test(NAME integration.place_restart COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_place_restart.sh)
set_tests_properties(integration.place_restart PROPERTIES LABELS integration TIMEOUT 180 RUN_SERIAL TRUE
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# The secure local deployment (deploy/secure/local.yaml, DDS Security) end to end, with a participant
# without certificate that must receive nothing while it runs.
add_test(NAME integration.secure_deployment COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_secure_deployment.sh)
set_tests_properties(integration.secure_deployment PROPERTIES LABELS integration TIMEOUT 180 RUN_SERIAL TRUE
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# issue 20: an estimator started in a saved map without a pose (deploy/localize.yaml): mapping, then
# localize in its map, extend it, then a corrupt map (~4 x 25 s).
add_test(NAME integration.localize_deployment COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_localize_deployment.sh)
set_tests_properties(integration.localize_deployment PROPERTIES LABELS integration TIMEOUT 500 RUN_SERIAL TRUE
  ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

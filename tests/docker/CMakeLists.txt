# Container tests (label docker; root): a private Docker engine (dockerd --bridge=none --iptables=false
# in a network namespace of the test's), the image from this build (docker/Dockerfile.prebuilt: the
# host's binaries plus the libraries ldd lists, no second compilation) and the compose files of
# deploy/compose. docker.engine starts the engine and builds the image once (ctest fixture "docker"),
# docker.engine_stop removes everything. Each test exits 77 (SKIP) with the reason where no engine can
# start; see tests/docker/docker_lib.sh.
add_executable(deploy_probe deploy_probe.cpp)
target_link_libraries(deploy_probe PRIVATE dvslam::build_options dvslam::transport CLI11::CLI11)
set_target_properties(deploy_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

function(dvslam_docker_test name timeout)
  add_test(NAME ${name} COMMAND bash ${ARGN})
  set_tests_properties(${name} PROPERTIES LABELS docker RUN_SERIAL TRUE TIMEOUT ${timeout} SKIP_RETURN_CODE 77
    ENVIRONMENT "DVSLAM_BINARY_DIR=${PROJECT_BINARY_DIR};DVSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR};DVSLAM_DOCKER_STATE=${PROJECT_BINARY_DIR}/docker-test")
endfunction()
set(here ${CMAKE_CURRENT_SOURCE_DIR})
dvslam_docker_test(docker.engine 900 ${here}/docker_engine.sh start)
set_tests_properties(docker.engine PROPERTIES FIXTURES_SETUP docker)
dvslam_docker_test(docker.engine_stop 180 ${here}/docker_engine.sh stop)
set_tests_properties(docker.engine_stop PROPERTIES FIXTURES_CLEANUP docker)
foreach(t single_host split secure restart demo profile_mismatch)
  dvslam_docker_test(docker.${t} 420 ${here}/test_${t}.sh)
  set_tests_properties(docker.${t} PROPERTIES FIXTURES_REQUIRED docker)
endforeach()

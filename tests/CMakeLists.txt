# Test support: where the repository and the shared real data are (tests look data up at run time:
# $DVSLAM_DATA_DIR, else <repo>/../shared/data).
add_library(dvslam_test_support INTERFACE)
add_library(dvslam::test_support ALIAS dvslam_test_support)
target_include_directories(dvslam_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_definitions(dvslam_test_support INTERFACE
  DVSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DVSLAM_BINARY_DIR="${PROJECT_BINARY_DIR}")

add_subdirectory(unit)
add_subdirectory(integration)
add_subdirectory(system)
add_subdirectory(accuracy)
add_subdirectory(interop)
add_subdirectory(fuzz)
add_subdirectory(docker)

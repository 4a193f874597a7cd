# Target helpers: every target of ours gets C++20, our warnings (as errors) and the sanitizer, through
# the interface target dvslam_build_options. Nothing is set globally.
include_guard(GLOBAL)

add_library(dvslam_build_options INTERFACE)
add_library(dvslam::build_options ALIAS dvslam_build_options)
target_compile_features(dvslam_build_options INTERFACE cxx_std_20)
target_compile_options(dvslam_build_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
    -Wcast-align -Woverloaded-virtual -Wimplicit-fallthrough -Werror>)

if(DVSLAM_SANITIZER)
  if(NOT DVSLAM_SANITIZER MATCHES "^(address|undefined|thread)$")
    message(FATAL_ERROR "DVSLAM_SANITIZER must be address, undefined or thread (got '${DVSLAM_SANITIZER}')")
  endif()
  target_compile_options(dvslam_build_options INTERFACE -fsanitize=${DVSLAM_SANITIZER} -fno-omit-frame-pointer -g)
  target_link_options(dvslam_build_options INTERFACE -fsanitize=${DVSLAM_SANITIZER})
endif()

# For third-party / generated code: C++20 and the sanitizer, but not our warning set.
add_library(dvslam_generated_options INTERFACE)
target_compile_features(dvslam_generated_options INTERFACE cxx_std_20)
if(DVSLAM_SANITIZER)
  target_compile_options(dvslam_generated_options INTERFACE -fsanitize=${DVSLAM_SANITIZER} -fno-omit-frame-pointer -g)
  target_link_options(dvslam_generated_options INTERFACE -fsanitize=${DVSLAM_SANITIZER})
endif()

# dvslam_library(<name> SOURCES ... [PUBLIC ...] [PRIVATE ...])
# Creates dvslam_<name> (alias dvslam::<name>) with include/ as its public include directory.
function(dvslam_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(dvslam_${name} STATIC ${ARG_SOURCES})
  add_library(dvslam::${name} ALIAS dvslam_${name})
  target_include_directories(dvslam_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(dvslam_${name} PUBLIC ${ARG_PUBLIC} PRIVATE dvslam::build_options ${ARG_PRIVATE})
  target_compile_features(dvslam_${name} PUBLIC cxx_std_20)
  set_target_properties(dvslam_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# dvslam_executable(<target> OUTPUT <binary name> SOURCES ... [LIBS ...])
function(dvslam_executable target)
  cmake_parse_arguments(ARG "" "OUTPUT" "SOURCES;LIBS" ${ARGN})
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE dvslam::build_options ${ARG_LIBS})
  if(ARG_OUTPUT)
    set_target_properties(${target} PROPERTIES OUTPUT_NAME ${ARG_OUTPUT})
  endif()
endfunction()

# dvslam_gtest(<name> SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s] [RUN_SERIAL])
# One GoogleTest binary; each TEST becomes a ctest test carrying the labels.
function(dvslam_gtest name)
  cmake_parse_arguments(ARG "RUN_SERIAL" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE dvslam::build_options dvslam::test_support ${ARG_LIBS}
    GTest::gtest GTest::gtest_main Threads::Threads)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  set(props LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT})
  if(ARG_RUN_SERIAL)
    list(APPEND props RUN_SERIAL TRUE)
  endif()
  gtest_discover_tests(${name} TEST_PREFIX "${name}." DISCOVERY_TIMEOUT 120
    PROPERTIES ${props})
endfunction()

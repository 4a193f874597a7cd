cmake_minimum_required(VERSION 3.25)
project(dvslam VERSION 0.1.0 DESCRIPTION "Distributed visual SLAM for ground robots" LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DVSLAM_BUILD_TESTS "Build the test suites" ON)
option(DVSLAM_BUILD_BENCHMARKS "Build the benchmarks" ON)
set(DVSLAM_SANITIZER "" CACHE STRING "Sanitizer for our targets: address|undefined|thread (empty: none)")
set_property(CACHE DVSLAM_SANITIZER PROPERTY STRINGS "" address undefined thread)

# Outputs in one place so tools, services and tests find each other: build/bin, build/lib.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(DvslamTargets)
include(DvslamFastddsgen)
include(DvslamProtobuf)
include(DvslamEmbed)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d flann videoio)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(Threads REQUIRED)

if(DVSLAM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(DVSLAM_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Wire types (generated at build time; nothing generated is committed) and persisted schemas.
add_subdirectory(idl)

# Pure libraries (no DDS): the dependency rule of DESIGN.md.
add_subdirectory(common/core)
add_subdirectory(common/eval)
add_subdirectory(common/datasets)
add_subdirectory(common/persist)
add_subdirectory(common/estimation)
add_subdirectory(common/checkpoint)
add_subdirectory(common/sim)
add_subdirectory(common/vision)
add_subdirectory(common/place)
add_subdirectory(common/localization)
add_subdirectory(common/runtime)
# The only library that sees DDS types.
add_subdirectory(common/transport)

add_subdirectory(services)
add_subdirectory(tools)
# Benchmark binaries that are built with the tools, whatever DVSLAM_BUILD_BENCHMARKS says: the tools'
# old subcommands run them (dvslam-place bench, dvslam-features bench|frontend) and the estimation
# tests build on the estimator benchmarks' world.
add_subdirectory(bench/estimators)
add_subdirectory(bench/place)
add_subdirectory(bench/features)

if(DVSLAM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(DVSLAM_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Fuzzing of every decoder (issue 9). target_*.cpp hold one function per decoder family (targets.hpp); used by
#  - test_fuzz_decoders (always built, label unit): corpus + seeded mutations, any compiler;
#  - fuzz_<target> libFuzzer binaries when DVSLAM_BUILD_FUZZERS=ON (clang only, in a separate build dir:
#    CC=clang CXX=clang++ cmake -S . -B build-fuzz -DDVSLAM_BUILD_FUZZERS=ON -DDVSLAM_SANITIZER=address;
#    bench/bench_fuzz.sh does exactly that and runs each for a bounded time).
option(DVSLAM_BUILD_FUZZERS "Build the libFuzzer binaries (needs clang: CC=clang CXX=clang++)" OFF)

if(DVSLAM_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "DVSLAM_BUILD_FUZZERS needs clang (configure a separate build dir with CC=clang CXX=clang++)")
  endif()
  # Coverage instrumentation for the libFuzzer engine on all of our code (decoders included). Warnings stay
  # on but are not errors here: the warning set is tuned for g++ (clang lacks -Wshadow=local).
  target_compile_options(dvslam_build_options INTERFACE -fsanitize=fuzzer-no-link -Wno-error -Wno-unknown-warning-option)
  target_compile_options(dvslam_generated_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

# One library per decoder family, so a fuzzer links (and a clang build compiles) only what it needs.
function(dvslam_fuzz_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC dvslam::core PRIVATE dvslam::build_options dvslam::test_support ${ARG_LIBS})
endfunction()
dvslam_fuzz_library(dvslam_fuzz_common SOURCES fuzz_common.cpp)
dvslam_fuzz_library(dvslam_fuzz_wire SOURCES target_wire.cpp LIBS dvslam_fuzz_common dvslam::transport)
dvslam_fuzz_library(dvslam_fuzz_files SOURCES target_files.cpp target_place_store.cpp
  LIBS dvslam_fuzz_common dvslam::checkpoint dvslam::persist dvslam::estimation dvslam::place dvslam::proto)
dvslam_fuzz_library(dvslam_fuzz_datasets SOURCES target_datasets.cpp LIBS dvslam_fuzz_common dvslam::datasets dvslam::datasets_mrclam)
dvslam_fuzz_library(dvslam_fuzz_config SOURCES target_config.cpp
  LIBS dvslam_fuzz_common dvslam::estimation dvslam::datasets_mrclam dvslam::place dvslam::sim dvslam::sim_paper
    dvslam::vision dvslam::transport)
dvslam_fuzz_library(dvslam_fuzz_targets SOURCES registry.cpp
  LIBS dvslam_fuzz_wire dvslam_fuzz_files dvslam_fuzz_datasets dvslam_fuzz_config dvslam_fuzz_common)

dvslam_gtest(test_fuzz_decoders SOURCES test_fuzz_decoders.cpp LIBS dvslam_fuzz_targets LABELS unit TIMEOUT 120)

dvslam_executable(dvslam_fuzz_seeds OUTPUT dvslam-fuzz-seeds SOURCES make_seeds.cpp LIBS dvslam_fuzz_targets CLI11::CLI11)

if(DVSLAM_BUILD_FUZZERS)
  set(DVSLAM_FUZZ_TARGETS wire config persist_file checkpoint place datasets place_store)
  set(lib_wire dvslam_fuzz_wire)
  set(lib_config dvslam_fuzz_config)
  set(lib_persist_file dvslam_fuzz_files)
  set(lib_checkpoint dvslam_fuzz_files)
  set(lib_place dvslam_fuzz_files)
  set(lib_datasets dvslam_fuzz_datasets)
  set(lib_place_store dvslam_fuzz_files)
  foreach(t IN LISTS DVSLAM_FUZZ_TARGETS)
    dvslam_executable(fuzz_${t} OUTPUT fuzz_${t} SOURCES fuzz_main.cpp LIBS ${lib_${t}} dvslam_fuzz_common)
    target_include_directories(fuzz_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(fuzz_${t} PRIVATE DVSLAM_FUZZ_TARGET=${t})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endforeach()
  list(TRANSFORM DVSLAM_FUZZ_TARGETS PREPEND fuzz_)
  add_custom_target(fuzzers DEPENDS ${DVSLAM_FUZZ_TARGETS})
endif()

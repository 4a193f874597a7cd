# dvslam-place: train / inspect / query / evaluate the place-recognition vocabulary and database (and
# `bench`, an alias of dvslam-bench-place).
dvslam_executable(dvslam_place_tool OUTPUT dvslam-place
  SOURCES main.cpp eval.cpp loop_closure.cpp world_frames.cpp
  LIBS dvslam::place dvslam::vision dvslam::sim dvslam::eval dvslam::estimation dvslam::persist dvslam::proto opencv_imgcodecs
       CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(dvslam_place_tool PRIVATE ${PROJECT_SOURCE_DIR}/tools)
# `dvslam-place bench` runs dvslam-bench-place (bench/place).
add_dependencies(dvslam_place_tool dvslam_bench_place)

# The vocabulary that the deployments' place_recognition service uses (deploy/config/place.yaml):
# trained at build time on the *other* built-in world (twin_loops), so that the default world
# (office_loop) is never recognized with a vocabulary trained on itself. Nothing generated is committed.
set(DVSLAM_VOCABULARY ${PROJECT_BINARY_DIR}/share/vocabulary.pb)
add_custom_command(OUTPUT ${DVSLAM_VOCABULARY}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/share
  COMMAND $<TARGET_FILE:dvslam_place_tool> train --world twin_loops --rate 1 --max-images 240 --levels 5
          --out ${DVSLAM_VOCABULARY} > ${PROJECT_BINARY_DIR}/share/vocabulary.json
  DEPENDS dvslam_place_tool
  COMMENT "Training the deployments' place-recognition vocabulary (twin_loops world)")
add_custom_target(dvslam_vocabulary ALL DEPENDS ${DVSLAM_VOCABULARY})

# Services: each is a small library (its logic, testable in-process) + a main.cpp of a few lines.
add_subdirectory(common)
add_subdirectory(launcher)
add_subdirectory(odometry_bridge)
add_subdirectory(place_recognition)
add_subdirectory(camera_capture)
add_subdirectory(feature_frontend)
add_subdirectory(estimator)

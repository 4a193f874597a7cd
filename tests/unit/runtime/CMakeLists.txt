dvslam_gtest(test_runtime
  SOURCES test_estimator_session.cpp test_frontend_session.cpp test_keyframe_policy.cpp test_localization_session.cpp
  LIBS dvslam::runtime)

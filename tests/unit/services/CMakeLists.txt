dvslam_gtest(test_services_logic
  SOURCES test_frontend_service.cpp
  LIBS dvslam::feature_frontend dvslam::service_camera dvslam::datasets)

dvslam_gtest(test_estimator_options
  SOURCES test_estimator_options.cpp
  LIBS dvslam::estimator)

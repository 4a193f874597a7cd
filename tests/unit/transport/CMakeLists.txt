dvslam_gtest(test_transport_wire
  SOURCES test_wire.cpp
  LIBS dvslam::transport)

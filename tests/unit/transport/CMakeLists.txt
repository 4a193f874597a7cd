dvslam_gtest(test_transport_wire
  SOURCES test_wire.cpp
  LIBS dvslam::transport)

# The "no writer of <topic>" diagnosis of the status reporter (plain logic, no DDS entity created).
dvslam_gtest(test_stream_watch
  SOURCES test_stream_watch.cpp
  LIBS dvslam::transport)

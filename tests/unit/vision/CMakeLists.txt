# unit tests of common/vision

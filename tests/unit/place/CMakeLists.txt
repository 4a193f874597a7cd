# unit tests of common/place

# unit tests of common/transport

# unit tests of common/sim

# unit tests of common/estimation

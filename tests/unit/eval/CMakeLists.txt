# unit tests of common/eval

# unit tests of common/datasets

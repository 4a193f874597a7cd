# accuracy tests (label: accuracy)

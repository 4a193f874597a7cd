# integration tests (label: integration)

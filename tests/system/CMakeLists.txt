# system tests (label: system)

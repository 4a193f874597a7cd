# offline tools; one folder per tool
add_subdirectory(sim)
add_subdirectory(bench_estimators)

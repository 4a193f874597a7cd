# offline tools; one folder per tool
add_subdirectory(features)
add_subdirectory(place)
add_subdirectory(sim)
add_subdirectory(bench_estimators)
add_subdirectory(world)

# offline tools; one folder per tool
add_subdirectory(place)
add_subdirectory(world)
add_subdirectory(sim)

# offline tools; one folder per tool
add_subdirectory(sim)

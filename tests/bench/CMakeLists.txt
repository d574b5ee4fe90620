# Benchmarks: programs that print figures (never timed tests).
add_executable(bench_engine bench_engine.cpp)
target_link_libraries(bench_engine PRIVATE tubeguard::engine process_tuning)

add_subdirectory(render)

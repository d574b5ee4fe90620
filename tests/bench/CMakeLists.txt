# Benchmarks: programs that print figures (never timed tests).
# With the hand-written plants the documents replaced, to compare the two.
add_executable(bench_engine bench_engine.cpp plant_compare.cpp compile_figure.cpp
  ${PROJECT_SOURCE_DIR}/tests/engine/reference_plants.cpp)
target_link_libraries(bench_engine PRIVATE tubeguard::engine api process_tuning)

# The expression tape of model documents: compiling a 10,000-node model, evaluating a step.
add_executable(bench_expr bench_expr.cpp)
target_link_libraries(bench_expr PRIVATE expr)

add_subdirectory(render)

# The state folder of 256 day-old sessions, for recovery/recovery.sh.
add_executable(make_recovery_state recovery/make_state.cpp)
target_link_libraries(make_recovery_state PRIVATE server_lib process_tuning)

# What one session holds through its model document, counted and measured (glibc's malloc: no
# tcmalloc here, so that mallinfo2 sees every allocation).
add_executable(bench_model_memory model_memory.cpp)
target_include_directories(bench_model_memory PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(bench_model_memory PRIVATE api)

# An external plant's step over loopback, HTTP keep-alive against the WebSocket, for 1 and 100
# sessions, against a running server (tests/bench/external/external.sh starts one).
find_package(Threads REQUIRED)
add_executable(bench_external external/bench_external.cpp)
# Beast through server_lib, which finds Boost.
target_link_libraries(bench_external PRIVATE server_lib Threads::Threads)

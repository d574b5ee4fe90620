# Speed of the report figure against matplotlib: bench_render, matplotlib_plot.py and run.sh,
# which drives both (see run.sh). A program that prints figures, never a timed test.
add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE report render)

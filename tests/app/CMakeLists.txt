# `serve` options and configuration file, on their own (the sources, not the binary).
add_executable(serve_config_tests serve_config_test.cpp)
target_link_libraries(serve_config_tests PRIVATE serve_config GTest::gtest_main)
# The option table is checked against the help text and the header's key list.
target_compile_definitions(serve_config_tests PRIVATE TUBEGUARD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tubeguard_gtests(serve_config_tests)

# The executables' process tuning: the allocation rounding.
add_executable(process_tuning_tests process_tuning_test.cpp)
target_link_libraries(process_tuning_tests PRIVATE process_tuning GTest::gtest_main)
tubeguard_gtests(process_tuning_tests)

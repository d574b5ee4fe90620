# `serve` options and configuration file, on their own (the sources, not the binary).
add_executable(serve_config_tests serve_config_test.cpp)
target_link_libraries(serve_config_tests PRIVATE serve_config GTest::gtest_main)
tubeguard_gtests(serve_config_tests)

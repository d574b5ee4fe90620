# The report figure built from samples, rendered for real (OSMesa).
file(GLOB REPORT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(report_tests ${REPORT_TEST_SOURCES})
target_include_directories(report_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/render)
target_link_libraries(report_tests PRIVATE report GTest::gtest_main)
tubeguard_gtests(report_tests)

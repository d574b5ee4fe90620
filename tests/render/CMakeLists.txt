# The plotting layer against a real OSMesa context: pixels, layout and PNG bytes.
file(GLOB RENDER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(render_tests ${RENDER_TEST_SOURCES})
target_link_libraries(render_tests PRIVATE render GTest::gtest_main)
tubeguard_gtests(render_tests)

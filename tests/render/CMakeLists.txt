# The plotting layer against a real OSMesa context: pixels, PNG bytes, the report figure built
# from samples and the samples CSV it reads, and `tubeguard plot` as a command.
file(GLOB RENDER_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(RENDER_TEST_SOURCES)
  add_executable(render_tests ${RENDER_TEST_SOURCES})
  target_link_libraries(render_tests PRIVATE render report GTest::gtest_main)
  gtest_discover_tests(render_tests DISCOVERY_TIMEOUT 60)
endif()

add_test(NAME cli.plot
  COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/plot_test.sh $<TARGET_FILE:tubeguard>
    ${PROJECT_SOURCE_DIR}/tests/scenarios ${CMAKE_BINARY_DIR}/artifacts/plot-cli)

find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per layer, mirroring the source tree.
file(GLOB ENGINE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/engine/*.cpp)
if(ENGINE_TEST_SOURCES)
  add_executable(engine_tests ${ENGINE_TEST_SOURCES})
  target_link_libraries(engine_tests PRIVATE tubeguard::engine GTest::gtest_main)
  gtest_discover_tests(engine_tests DISCOVERY_TIMEOUT 60)
endif()

file(GLOB API_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/api/*.cpp)
if(API_TEST_SOURCES)
  add_executable(api_tests ${API_TEST_SOURCES})
  target_link_libraries(api_tests PRIVATE api GTest::gtest_main)
  target_compile_definitions(api_tests PRIVATE
    TUBEGUARD_SCENARIO_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenarios")
  gtest_discover_tests(api_tests DISCOVERY_TIMEOUT 60)
endif()

add_subdirectory(cli)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(server)
add_subdirectory(app)
add_subdirectory(deploy)

if(TUBEGUARD_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Includes across the layers (ARCHITECTURE.md), and the check itself on a tree made to fail.
add_test(NAME layers.includes COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh
  ${PROJECT_SOURCE_DIR})
add_test(NAME layers.selftest COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_selftest.sh
  ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh)

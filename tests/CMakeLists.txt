find_package(GTest REQUIRED)
include(GoogleTest)

# tubeguard_gtests(TARGET [TIMEOUT SECONDS] [PREFIX P] [LABELS L...]): the program's tests under
# ctest, one per test case (named P + Suite.Case). Under the sanitizers a process costs far more to start (shadow memory, every
# library mapped), so there the program runs whole, in four shards.
function(tubeguard_gtests target)
  cmake_parse_arguments(ARG "" "TIMEOUT;PREFIX" "LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  set(labels)
  if(ARG_LABELS)
    set(labels LABELS "${ARG_LABELS}")
  endif()
  if(TUBEGUARD_SANITIZE OR TUBEGUARD_TSAN)
    foreach(i RANGE 3)
      add_test(NAME ${target}.shard${i} COMMAND ${target})
      set_tests_properties(${target}.shard${i} PROPERTIES TIMEOUT 3000
        ENVIRONMENT "GTEST_TOTAL_SHARDS=4;GTEST_SHARD_INDEX=${i}" ${labels})
    endforeach()
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_PREFIX "${ARG_PREFIX}"
      PROPERTIES TIMEOUT ${ARG_TIMEOUT} ${labels})
  endif()
endfunction()

# One test program per layer, mirroring the source tree.
file(GLOB ENGINE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/engine/*.cpp)
if(ENGINE_TEST_SOURCES)
  add_executable(engine_tests ${ENGINE_TEST_SOURCES})
  target_link_libraries(engine_tests PRIVATE tubeguard::engine GTest::gtest_main)
  tubeguard_gtests(engine_tests)
  if(TUBEGUARD_TSAN)
    # The engine's test of sessions stepped on several threads, for the tsan test preset: Ipopt
    # itself is not instrumented, everything of ours around it (the KKT solver included) is.
    add_test(NAME engine.several_threads
      COMMAND engine_tests --gtest_filter=*SeveralThreads* --gtest_brief=1)
    set_tests_properties(engine.several_threads PROPERTIES LABELS threads TIMEOUT 3000)
  endif()
endif()

file(GLOB API_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/api/*.cpp)
if(API_TEST_SOURCES)
  add_executable(api_tests ${API_TEST_SOURCES})
  # process_tuning as in the executable: Ipopt's CPU clock from the monotonic clock. With
  # getrusage()'s, whose user time may not move across a short solve, the tests of a 1e-9 s
  # time limit would pass or fail with the machine's load.
  target_link_libraries(api_tests PRIVATE api process_tuning GTest::gtest_main)
  target_compile_definitions(api_tests PRIVATE
    TUBEGUARD_SCENARIO_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenarios"
    TUBEGUARD_OPENAPI="${PROJECT_SOURCE_DIR}/api/openapi.yaml"
    TUBEGUARD_CONTRACT="${PROJECT_SOURCE_DIR}/api/CONTRACT.md"
    TUBEGUARD_MODELS_DIR="${PROJECT_SOURCE_DIR}/engine/models")
  if(TUBEGUARD_SANITIZE)
    target_compile_definitions(api_tests PRIVATE TUBEGUARD_SANITIZED)
  endif()
  tubeguard_gtests(api_tests)
endif()

add_subdirectory(campaign)
add_subdirectory(cli)
add_subdirectory(client)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(server)
add_subdirectory(app)
add_subdirectory(deploy)
add_subdirectory(slurm)

if(TUBEGUARD_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Includes across the layers (ARCHITECTURE.md), and the check itself on a tree made to fail.
add_test(NAME layers.includes COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh
  ${PROJECT_SOURCE_DIR})
add_test(NAME layers.selftest COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_selftest.sh
  ${CMAKE_CURRENT_SOURCE_DIR}/layers/layers_test.sh)
# CONTRIBUTING's file length, beside them.
add_test(NAME layers.file_length COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/file_length_test.sh
  ${PROJECT_SOURCE_DIR})
add_test(NAME layers.file_length_selftest
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layers/file_length_selftest.sh
  ${CMAKE_CURRENT_SOURCE_DIR}/layers/file_length_test.sh)

# libFuzzer targets, each linked with the real libraries it drives (TUBEGUARD_FUZZ instruments
# those for coverage). Under ctest each target fuzzes for a bounded time from a scratch copy of
# its seed corpus in the build folder, and replays the saved inputs of past findings once.
set(TUBEGUARD_FUZZ_SECONDS 20 CACHE STRING "Seconds each fuzz target runs under ctest")

# Each target's dictionary goes next to it as NAME.dict (deploy/fuzz.sh finds it there).
# tubeguard_dict(NAME FILES...): the files' words together.
function(tubeguard_dict name)
  set(words "")
  foreach(f ${ARGN})
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f})
    file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${f} w)
    string(APPEND words "${w}")
  endforeach()
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${name}.dict "${words}")
endfunction()
tubeguard_dict(fuzz_scenario contract.dict)
tubeguard_dict(fuzz_command contract.dict)
tubeguard_dict(fuzz_campaign campaign.dict contract.dict)
tubeguard_dict(fuzz_samples_csv csv.dict)
tubeguard_dict(fuzz_http http.dict contract.dict)
tubeguard_dict(fuzz_ws_message contract.dict)
tubeguard_dict(fuzz_model model.dict)
tubeguard_dict(fuzz_expr expr.dict)
tubeguard_dict(fuzz_measurement contract.dict)
tubeguard_dict(fuzz_record contract.dict)

add_custom_target(fuzzers)
set(_fuzz_env
  "LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/lsan.supp:print_suppressions=0"
  "UBSAN_OPTIONS=print_stacktrace=1")
math(EXPR _fuzz_timeout "${TUBEGUARD_FUZZ_SECONDS} * 2 + 120")

# tubeguard_fuzzer(NAME LIBRARIES...): NAME.cpp, its corpus/NAME and regressions/NAME.
function(tubeguard_fuzzer name)
  set(dict "")
  if(EXISTS ${CMAKE_CURRENT_BINARY_DIR}/${name}.dict)
    set(dict ${CMAKE_CURRENT_BINARY_DIR}/${name}.dict)
  endif()
  add_executable(${name} ${name}.cpp)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers ${name})

  string(REGEX REPLACE "^fuzz_" "fuzz." test ${name})
  add_test(NAME ${test}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz-one.sh $<TARGET_FILE:${name}>
      ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_BINARY_DIR}/work/${name}
      ${TUBEGUARD_FUZZ_SECONDS} ${dict})
  set_tests_properties(${test} PROPERTIES
    LABELS fuzz TIMEOUT ${_fuzz_timeout} ENVIRONMENT "${_fuzz_env}")

  file(GLOB _found CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}/*)
  if(_found)
    # Replays fail on any single allocation past 512 MiB too (a corrupt length believed).
    add_test(NAME ${test}.regressions
      COMMAND ${name} -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=512 ${_found}
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(${test}.regressions PROPERTIES
      LABELS fuzz TIMEOUT 300 ENVIRONMENT "${_fuzz_env}")
  endif()
endfunction()

# The UTF-8 checks of server/uri.cpp on their own, so that only fuzz_http waits for all of
# the server library.
add_library(fuzz_uri_lib OBJECT ${PROJECT_SOURCE_DIR}/server/uri.cpp)
target_include_directories(fuzz_uri_lib PUBLIC ${PROJECT_SOURCE_DIR})
# uri.cpp decodes UTF-8 with api/json_text.hpp's decoder.
target_link_libraries(fuzz_uri_lib PUBLIC api)

# The WAL reader of server/state.cpp on its own (it needs no SQLite).
add_library(fuzz_wal_lib OBJECT ${PROJECT_SOURCE_DIR}/server/wal.cpp)
target_include_directories(fuzz_wal_lib PUBLIC ${PROJECT_SOURCE_DIR})

tubeguard_fuzzer(fuzz_scenario api fuzz_uri_lib)
tubeguard_fuzzer(fuzz_command api fuzz_uri_lib process_tuning)
tubeguard_fuzzer(fuzz_campaign campaign_lib fuzz_uri_lib)
tubeguard_fuzzer(fuzz_samples_csv api report fuzz_uri_lib)
tubeguard_fuzzer(fuzz_uri fuzz_uri_lib)
tubeguard_fuzzer(fuzz_http server_lib process_tuning)
tubeguard_fuzzer(fuzz_ws_message server_lib process_tuning)
tubeguard_fuzzer(fuzz_png render)
tubeguard_fuzzer(fuzz_wal fuzz_wal_lib)
tubeguard_fuzzer(fuzz_checkpoint api fuzz_uri_lib)
tubeguard_fuzzer(fuzz_model api fuzz_uri_lib)
tubeguard_fuzzer(fuzz_expr expr)
tubeguard_fuzzer(fuzz_measurement api fuzz_uri_lib)
tubeguard_fuzzer(fuzz_record api fuzz_uri_lib)

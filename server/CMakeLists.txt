# Transport and time, and the main of the single tubeguard binary.
find_package(Threads REQUIRED)
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/server/version.hpp @ONLY)
# The OpenAPI document is compiled in, so the binary reads nothing from the tree at run time.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/api/openapi.yaml)
file(READ ${PROJECT_SOURCE_DIR}/api/openapi.yaml TUBEGUARD_OPENAPI)
configure_file(openapi.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp @ONLY)
# One long string literal by design; clang's -Wpedantic counts it against C++'s minimum limit.
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp PROPERTIES
  COMPILE_OPTIONS -Wno-overlength-strings)

# Process-wide tuning of the solver stack; linked into each executable that steps sessions,
# since its Ipopt timer definitions only take effect from the executable itself.
add_library(process_tuning OBJECT process_tuning.cpp)
target_include_directories(process_tuning PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(process_tuning PUBLIC PkgConfig::IPOPT)

# The report figure (samples -> render::Figure), a library of its own so tests can use it.
add_library(report STATIC report.cpp)
target_include_directories(report PUBLIC ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(report PUBLIC api render)

# The service as a library: the executable, the in-process fuzz targets and tests link the same
# handler.
find_package(Boost 1.74 REQUIRED)
# Sessions survive a restart: their documents and command logs are kept in SQLite (state.cpp).
find_package(SQLite3 REQUIRED)
add_library(server_lib STATIC http.cpp uri.cpp service.cpp render_worker.cpp log.cpp serve_config.cpp
  state.cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp)
target_include_directories(server_lib PUBLIC ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(server_lib PUBLIC api report render Boost::boost Threads::Threads
  SQLite::SQLite3)

# `serve` options and configuration file, the event log, and the help text, compiled in like
# the OpenAPI document (deploy/ makes the man page from the same file).
configure_file(help.txt ${CMAKE_CURRENT_BINARY_DIR}/generated/help.txt @ONLY)
file(READ ${CMAKE_CURRENT_BINARY_DIR}/generated/help.txt TUBEGUARD_HELP)
configure_file(help.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/help.cpp @ONLY)

add_executable(tubeguard main.cpp cli_run.cpp cli_plot.cpp serve.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/help.cpp)
target_link_libraries(tubeguard PRIVATE server_lib process_tuning)

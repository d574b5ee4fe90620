# Transport and time: HTTP (Beast), the route table and its handlers, the session registry, the
# stepper pool, the session store, streams, metrics, the SQLite state and the event log. A
# library: the executable (app/), the tests and the fuzz targets link the same service.
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
# Sessions survive a restart: their documents and command logs are kept in SQLite (state.cpp).
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)  # the blocks of samples kept are deflated
# The Modbus/TCP client of plants behind a PLC (modbus_link.cpp); LGPL, linked
# dynamically. GLOBAL: the tests' Modbus server uses it too.
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET GLOBAL libmodbus)

# The OpenAPI document is compiled in, so the binary reads nothing from the tree at run time.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/api/openapi.yaml)
file(READ ${PROJECT_SOURCE_DIR}/api/openapi.yaml TUBEGUARD_OPENAPI)
configure_file(openapi.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp @ONLY)
# One long string literal by design; clang's -Wpedantic counts it against C++'s minimum limit.
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp PROPERTIES
  COMPILE_OPTIONS -Wno-overlength-strings)

add_library(server_lib STATIC http.cpp sse_session.cpp ws_session.cpp uri.cpp render_worker.cpp log.cpp state.cpp state_rows.cpp wal.cpp
  service.cpp entry.cpp registry.cpp session_store.cpp stepper.cpp recovery.cpp metrics.cpp
  errors.cpp reply.cpp routes.cpp session_routes.cpp output_routes.cpp streams.cpp
  campaign_queue.cpp campaign_routes.cpp model_routes.cpp model_memory.cpp modbus_link.cpp external_routes.cpp
  modbus_driver.cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/openapi.cpp)
target_include_directories(server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(server_lib PUBLIC campaign_lib api report render Boost::boost Threads::Threads
  SQLite::SQLite3 ZLIB::ZLIB PRIVATE PkgConfig::MODBUS)

# Integration tests of `tubeguard serve`: a real server process per test, real HTTP over
# loopback (Boost.Beast client, raw sockets for malformed requests and Server-Sent Events),
# and comparisons against `tubeguard run` of the same documents.
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)

add_executable(server_tests server_test.cpp operations_test.cpp hostile_test.cpp campaign_test.cpp
  models_test.cpp model_check_test.cpp model_memory_test.cpp
  harness.cpp
  ${PROJECT_SOURCE_DIR}/server/uri.cpp)  # with api::utf8_sequence, from api
target_include_directories(server_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(server_tests PRIVATE
  GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads Boost::boost render api)
target_compile_definitions(server_tests PRIVATE
  TUBEGUARD_BIN="$<TARGET_FILE:tubeguard>"
  TUBEGUARD_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/tests/scenarios"
  TUBEGUARD_CI_RUN="${PROJECT_SOURCE_DIR}/tests/client/ci-run.sh")
add_dependencies(server_tests tubeguard)
# Each test starts its own server, so the tests are independent and may run in parallel.
tubeguard_gtests(server_tests LABELS server)

# Every link an answer carries is a route of the table: in process, against server_lib.
add_executable(links_tests links_test.cpp)
target_link_libraries(links_tests PRIVATE server_lib GTest::gtest_main)
target_compile_definitions(links_tests PRIVATE
  TUBEGUARD_CAMPAIGN="${PROJECT_SOURCE_DIR}/tests/campaigns/small.json")
tubeguard_gtests(links_tests LABELS server)

# The state database on real files (server/state.cpp).
add_executable(state_tests state_test.cpp)
target_link_libraries(state_tests PRIVATE server_lib GTest::gtest_main)
tubeguard_gtests(state_tests LABELS server)

# Sessions surviving a killed server: the real binary, restarted on the same --state-dir, against
# `tubeguard run` of the same documents.
find_package(SQLite3 REQUIRED)
add_executable(recovery_tests recovery_test.cpp harness.cpp)
target_link_libraries(recovery_tests PRIVATE
  GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads Boost::boost SQLite::SQLite3)
target_compile_definitions(recovery_tests PRIVATE TUBEGUARD_BIN="$<TARGET_FILE:tubeguard>")
add_dependencies(recovery_tests tubeguard)
tubeguard_gtests(recovery_tests TIMEOUT 600 LABELS server)

# External plants over HTTP: the exchange, its bounds, the deadline, the record, and recovery on
# a restarted server (the real binary, as above).
add_executable(external_tests external_test.cpp harness.cpp)
target_include_directories(external_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(external_tests PRIVATE
  GTest::gtest_main nlohmann_json::nlohmann_json Threads::Threads Boost::boost)
target_compile_definitions(external_tests PRIVATE TUBEGUARD_BIN="$<TARGET_FILE:tubeguard>")
add_dependencies(external_tests tubeguard)
tubeguard_gtests(external_tests TIMEOUT 600 LABELS server)

# api/openapi.yaml's paths and plot panels, and the help's panels, against the route table and
# the report's panels.
add_executable(contract_tests contract_test.cpp)
target_link_libraries(contract_tests PRIVATE server_lib GTest::gtest_main)
target_compile_definitions(contract_tests PRIVATE
  TUBEGUARD_OPENAPI="${PROJECT_SOURCE_DIR}/api/openapi.yaml"
  TUBEGUARD_HELP="${PROJECT_SOURCE_DIR}/app/help.txt")
tubeguard_gtests(contract_tests)

# The route handlers in process (server_lib, no sockets): each handler class with the
# collaborators it is made with, and the route table over them.
add_executable(handlers_tests handlers_test.cpp)
target_link_libraries(handlers_tests PRIVATE server_lib GTest::gtest_main)
tubeguard_gtests(handlers_tests LABELS server)

# The server's Modbus/TCP client (server/modbus_link, server/modbus_driver) against a PLC of its
# own on loopback: modbus_tanks_server, libmodbus' server API over the coupled tanks, started per
# test as a child process.
add_executable(modbus_tanks_server modbus_tanks_server.cpp)
target_link_libraries(modbus_tanks_server PRIVATE server_lib PkgConfig::MODBUS)
add_executable(modbus_tests modbus_test.cpp)
target_link_libraries(modbus_tests PRIVATE server_lib GTest::gtest_main Threads::Threads)
target_compile_definitions(modbus_tests PRIVATE
  TUBEGUARD_MODBUS_TANKS="$<TARGET_FILE:modbus_tanks_server>")
add_dependencies(modbus_tests modbus_tanks_server)
tubeguard_gtests(modbus_tests LABELS server)

# GET /v1/sessions/{id}/ws in process, over loopback: the HTTP server and the router in front of
# an exchange of the test's own (and a whole Service), and a Beast WebSocket client.
add_executable(ws_tests ws_test.cpp)
target_link_libraries(ws_tests PRIVATE server_lib GTest::gtest_main)
tubeguard_gtests(ws_tests LABELS server)

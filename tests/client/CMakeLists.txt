# The clients in this folder, run against a real `tubeguard serve` on a free loopback port.
# external_plant.py closes the loop of an external plant over HTTP: three runs of 65 s of plant
# time each. Not under the sanitizers (a step costs ~15x more there, for code the server tests
# already cover).
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(STATUS "python3 not found: client.external_plant is not registered")
elseif(NOT (TUBEGUARD_SANITIZE OR TUBEGUARD_TSAN))
  add_test(NAME client.external_plant
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/external_plant_test.py
      $<TARGET_FILE:tubeguard> ${PROJECT_SOURCE_DIR}/tests/scenarios)
  set_tests_properties(client.external_plant PROPERTIES TIMEOUT 900 LABELS server)
  # A session driving the simulated tanks over Modbus/TCP: the paper's attack detected as in a
  # simulated run, and the Modbus server's restart survived.
  add_test(NAME client.modbus_session
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/modbus_session_test.py
      $<TARGET_FILE:tubeguard> $<TARGET_FILE:modbus_tanks_server> ${PROJECT_SOURCE_DIR}/tests/scenarios)
  set_tests_properties(client.modbus_session PROPERTIES TIMEOUT 900 LABELS server)
endif()

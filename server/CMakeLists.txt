# Transport and time, and the main of the single tubeguard binary.
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/server/version.hpp @ONLY)
add_executable(tubeguard main.cpp cli_run.cpp)
target_include_directories(tubeguard PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(tubeguard PRIVATE api)

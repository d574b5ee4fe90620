# Transport and time, and the main of the single tubeguard binary.
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/server/version.hpp @ONLY)

# Process-wide tuning of the solver stack; linked into each executable that steps sessions,
# since its Ipopt timer definitions only take effect from the executable itself.
add_library(process_tuning OBJECT process_tuning.cpp)
target_include_directories(process_tuning PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(process_tuning PUBLIC PkgConfig::IPOPT)

add_executable(tubeguard main.cpp cli_run.cpp)
target_include_directories(tubeguard PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(tubeguard PRIVATE api process_tuning)

# The contract: scenario JSON <-> engine types, validation, results, samples.
add_library(api STATIC scenario.cpp json_text.cpp result.cpp csv.cpp run.cpp live.cpp trace.cpp replay.cpp)
target_include_directories(api PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(api PUBLIC tubeguard::engine nlohmann_json::nlohmann_json)

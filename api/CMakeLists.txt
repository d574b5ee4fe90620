# The contract: scenario JSON <-> engine types, validation, results, samples.
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/api/version.hpp @ONLY)

# The built-in models (engine/models/*.json) are compiled in, as raw string literals, so that the
# binary reads nothing from the tree at run time. Adding or removing a file reconfigures (the
# glob), and so does editing one (each is a configure dependency).
file(GLOB TUBEGUARD_MODEL_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/engine/models/*.json)
list(SORT TUBEGUARD_MODEL_FILES)
set(TUBEGUARD_MODEL_ROWS "")
foreach(f IN LISTS TUBEGUARD_MODEL_FILES)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${f})
  file(READ ${f} text)
  string(FIND "${text}" ")tg_model\"" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "${f} holds the delimiter of the raw string it is embedded in")
  endif()
  get_filename_component(stem ${f} NAME_WE)
  string(APPEND TUBEGUARD_MODEL_ROWS "      {\"${stem}\", R\"tg_model(${text})tg_model\"},\n")
endforeach()
configure_file(embedded_models.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_models.cpp
  @ONLY)
# Long string literals by design; clang's -Wpedantic counts them against C++'s minimum limit.
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_models.cpp PROPERTIES
  COMPILE_OPTIONS -Wno-overlength-strings)

add_library(api STATIC scenario.cpp scenario_detectors.cpp scenario_attacks.cpp validate.cpp
  json_text.cpp scenario_external.cpp result.cpp csv.cpp run.cpp live.cpp live_external.cpp sample_store.cpp live_event.cpp live_checkpoint.cpp trace.cpp replay.cpp
  model_document.cpp models.cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_models.cpp)
# The model check's report as JSON (api/model_check_json.hpp).
target_sources(api PRIVATE model_check_json.cpp)
target_include_directories(api PUBLIC ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(api PUBLIC tubeguard::engine nlohmann_json::nlohmann_json)

# The paper's scenarios, run through the real binary: each must meet its own `expect` block
# (exit status 0). Samples and results are kept in the build tree as artifacts.
file(GLOB SCENARIOS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/scenarios/*.json)
set(ARTIFACTS ${CMAKE_BINARY_DIR}/artifacts)
file(MAKE_DIRECTORY ${ARTIFACTS})
foreach(scenario ${SCENARIOS})
  get_filename_component(name ${scenario} NAME_WE)
  add_test(NAME scenario.${name}
    COMMAND tubeguard run ${scenario} --quiet
      --samples ${ARTIFACTS}/${name}.csv --result ${ARTIFACTS}/${name}.json)
endforeach()

add_test(NAME cli.behaviour
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:tubeguard>
    ${PROJECT_SOURCE_DIR}/tests/scenarios)

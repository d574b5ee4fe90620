# The paper's scenarios, run through the real binary: each must meet its own `expect` block
# (exit status 0). Samples, results and report images are kept in the build tree as artifacts.
file(GLOB SCENARIOS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/scenarios/*.json)
set(ARTIFACTS ${CMAKE_BINARY_DIR}/artifacts)
file(MAKE_DIRECTORY ${ARTIFACTS})
# Under the sanitizers a step costs ~15x more: two documents (the actuator attack, with its
# report image, and the attack-free tube) cover the same code as the rest, which the normal
# build runs in full. This keeps CI's two passes under its time budget.
set(SANITIZED_SCENARIOS nominal-tube-holds paper-fig5-tube-actuator-attack)
foreach(scenario ${SCENARIOS})
  get_filename_component(name ${scenario} NAME_WE)
  if(TUBEGUARD_SANITIZE AND NOT name IN_LIST SANITIZED_SCENARIOS)
    continue()
  endif()
  set(plot_args)
  if(name MATCHES "^paper-fig[34]")
    set(plot_args --inset 0:5.6)  # the paper's Fig. 3 inset: the tube holds before the attack
  elseif(name MATCHES "^compare-")
    set(plot_args --panels levels,residual,cusum,detectors)  # the detectors side by side
  elseif(name MATCHES "^response-trigger-")
    set(plot_args --panels levels,cusum,detectors)  # the primary and the watching trigger
  endif()
  add_test(NAME scenario.${name}
    COMMAND tubeguard run ${scenario} --quiet
      --samples ${ARTIFACTS}/${name}.csv --result ${ARTIFACTS}/${name}.json
      --png ${ARTIFACTS}/${name}.png ${plot_args})
  set_tests_properties(scenario.${name} PROPERTIES FIXTURES_SETUP scenario_outputs)
  list(APPEND RUN_SCENARIOS ${name})
endforeach()

# Every output byte of those runs against the recorded sums (tests/scenarios/golden.sha256).
add_test(NAME scenario.golden
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/golden_test.sh
    ${PROJECT_SOURCE_DIR}/tests/scenarios/golden.sha256 ${ARTIFACTS} ${RUN_SCENARIOS})
set_tests_properties(scenario.golden PROPERTIES FIXTURES_REQUIRED scenario_outputs)

add_test(NAME cli.behaviour
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:tubeguard>
    ${PROJECT_SOURCE_DIR}/tests/scenarios)

add_test(NAME cli.campaign
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/campaign_test.sh $<TARGET_FILE:tubeguard>
    ${PROJECT_SOURCE_DIR}/tests/campaigns/small.json)

add_test(NAME cli.plot
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot_test.sh $<TARGET_FILE:tubeguard>
    ${PROJECT_SOURCE_DIR}/tests/scenarios ${CMAKE_BINARY_DIR}/artifacts/plot-cli)

add_test(NAME cli.model
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/model_test.sh $<TARGET_FILE:tubeguard>)

# The shipped dataset recipe (100 runs, both plants) with --samples, checked for consistency, and
# the gzip'd, resumed, merged and refused forms of a small one. About a minute: the normal build
# only (under the sanitizers it would take a quarter of an hour).
find_package(Python3 COMPONENTS Interpreter)
# The stage-wise method against Ipopt on every scenario (exit status, unconverged solves, and at
# tol 1e-9 the first alarm and the overflow): three more runs of each, the normal build only.
if(NOT TUBEGUARD_SANITIZE AND Python3_Interpreter_FOUND)
  add_test(NAME scenario.agreement
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/agreement_test.py
      $<TARGET_FILE:tubeguard> ${PROJECT_SOURCE_DIR}/tests/scenarios ${ARTIFACTS}
      ${CMAKE_BINARY_DIR}/agreement)
  set_tests_properties(scenario.agreement PROPERTIES FIXTURES_REQUIRED scenario_outputs
    TIMEOUT 1800)
  # And on the paper's trade-off campaign cut to 10 seeds (50 runs each, about a minute):
  # the same detection probabilities, mean delays within 1%.
  add_test(NAME campaign.agreement
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/campaign_agreement_test.py
      $<TARGET_FILE:tubeguard> ${PROJECT_SOURCE_DIR}/tests/campaigns/paper-tradeoff.json
      ${CMAKE_BINARY_DIR}/campaign-agreement)
  set_tests_properties(campaign.agreement PROPERTIES TIMEOUT 1800)
endif()
if(NOT TUBEGUARD_SANITIZE AND Python3_Interpreter_FOUND)
  add_test(NAME cli.dataset
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/dataset_test.sh $<TARGET_FILE:tubeguard>
      ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/campaigns/dataset-two-plants.json
      ${PROJECT_SOURCE_DIR}/tests/campaigns/small.json)
endif()

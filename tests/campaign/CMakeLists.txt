# Campaigns (campaign/): the document's validation, the runs it expands to, detector sweeps
# against the detectors they copy, records and their table, and the summary's statistics. Runs
# are real closed loops (Ipopt), a few seconds of plant time each.
file(GLOB CAMPAIGN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(campaign_tests ${CAMPAIGN_TEST_SOURCES})
# process_tuning as in the executable (the tests of api_tests say why).
target_link_libraries(campaign_tests PRIVATE campaign_lib process_tuning GTest::gtest_main)
tubeguard_gtests(campaign_tests PREFIX campaign.)

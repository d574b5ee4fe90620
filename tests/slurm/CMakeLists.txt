# deploy/slurm/ on a single-node Slurm cluster the test brings up itself (munged, slurmctld,
# slurmd as its own processes): the array of shards and the merge against a local run, byte for
# byte. Fails when Slurm is not installed (deploy/install-deps.sh installs it); skipped (77) when
# not root. Not in the sanitizer builds: it tests the deployment scripts, not the code, and a
# campaign there would take ~15x longer.
if(NOT TUBEGUARD_SANITIZE AND NOT TUBEGUARD_TSAN)
  add_test(NAME slurm.campaign
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh $<TARGET_FILE:tubeguard>
      ${PROJECT_SOURCE_DIR})
  set_tests_properties(slurm.campaign PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 600
    RESOURCE_LOCK slurm)
endif()

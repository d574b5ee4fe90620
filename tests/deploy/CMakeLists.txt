# The Debian package, end to end, as root on the test machine: cpack, lintian, dpkg -i, the
# unit, the service as its ExecStart runs it, dpkg --purge. Skipped (77) when not root or without
# dpkg.
# Not in sanitizer builds: the package is of the normal build.
if(NOT TUBEGUARD_SANITIZE)
  add_test(NAME deploy.deb
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deb_test.sh ${CMAKE_BINARY_DIR} ${CMAKE_INSTALL_PREFIX})
  # It installs system-wide and loads the machine: alone.
  set_tests_properties(deploy.deb PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
    TIMEOUT 300)
endif()

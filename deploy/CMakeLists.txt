# Installation and the Debian package: `cmake --install BUILD` installs tubeguard, and
# `cpack -G DEB` in BUILD packages the same install rules as a .deb with a systemd unit.
include(GNUInstallDirs)

# The man page, from the same text as `tubeguard --help`.
configure_file(${PROJECT_SOURCE_DIR}/app/help.txt ${CMAKE_CURRENT_BINARY_DIR}/help.txt @ONLY)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.1 ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.1.gz
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/manpage.sh ${CMAKE_CURRENT_BINARY_DIR}/help.txt
    ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.1
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/manpage.sh ${CMAKE_CURRENT_BINARY_DIR}/help.txt
  COMMENT "Generating the man page tubeguard.1"
  VERBATIM)
add_custom_target(manpage ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.1.gz)

# Paths the unit and the conffile list name; the package uses the same prefix (see below).
set(TUBEGUARD_CONFIG ${CMAKE_INSTALL_FULL_SYSCONFDIR}/tubeguard/tubeguard.conf)
configure_file(debian/tubeguard.service.in ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.service @ONLY)
configure_file(debian/conffiles.in ${CMAKE_CURRENT_BINARY_DIR}/conffiles @ONLY)

file(GLOB TUBEGUARD_SCENARIOS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/scenarios/*.json)
install(TARGETS tubeguard RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/api/openapi.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/tubeguard)
install(FILES ${TUBEGUARD_SCENARIOS} DESTINATION ${CMAKE_INSTALL_DATADIR}/tubeguard/scenarios)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.1.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tubeguard.service DESTINATION lib/systemd/system)
install(FILES debian/tubeguard.conf DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/tubeguard)

# ---- The Debian package ---------------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tubeguard)
set(CPACK_PACKAGE_CONTACT "tubeguard <dev@tubeguard.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
  "detection of false-data-injection attacks by tube MPC and CUSUM")
string(CONCAT CPACK_PACKAGE_DESCRIPTION
  "tubeguard co-designs the controller and the detector of a cyber-physical system: a\n"
  "nonlinear MPC keeps the predicted outputs within a tube around a reference it commits to,\n"
  "and a CUSUM detector raises an alarm when the measured outputs leave it. It runs scenarios\n"
  "to completion (tubeguard run) and serves live sessions over a JSON HTTP API (tubeguard\n"
  "serve, the systemd service tubeguard.service).")
# The files sit where the unit and the conffile list say: under the configured prefix
# (/usr by default, see the top-level CMakeLists.txt).
set(CPACK_PACKAGING_INSTALL_PREFIX ${CMAKE_INSTALL_PREFIX})
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# Shared-library dependencies from dpkg-shlibdeps; the rest by name: adduser for postinst, the
# font the plots are drawn with.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, fonts-dejavu-core")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_CURRENT_BINARY_DIR}/conffiles
  ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst
  ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm
  ${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)

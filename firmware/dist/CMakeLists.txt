# Install layout of the kiosk firmware (Debian FHS; state under /var/lib so a read-only root works).
include(GNUInstallDirs)
install(TARGETS backreach RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT firmware)
install(FILES backreach.service DESTINATION lib/systemd/system COMPONENT firmware)
install(FILES 60-backreach.rules DESTINATION lib/udev/rules.d COMPONENT firmware)
install(FILES backreach.sysusers DESTINATION lib/sysusers.d RENAME backreach.conf COMPONENT firmware)
install(FILES ${CMAKE_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT firmware)

# Debian package maintainer scripts (create the user, reload udev and systemd, enable the service).
configure_file(postinst.in ${CMAKE_CURRENT_BINARY_DIR}/debian/postinst @ONLY)
configure_file(prerm.in ${CMAKE_CURRENT_BINARY_DIR}/debian/prerm @ONLY)

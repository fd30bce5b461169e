# Install layout of the kiosk firmware (Debian FHS; state under /var/lib so a read-only root works).
include(GNUInstallDirs)
install(TARGETS backreach RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT firmware)
install(FILES backreach.service DESTINATION lib/systemd/system COMPONENT firmware)
install(FILES 60-backreach.rules DESTINATION lib/udev/rules.d COMPONENT firmware)
install(FILES backreach.sysusers DESTINATION lib/sysusers.d RENAME backreach.conf COMPONENT firmware)
install(FILES ${CMAKE_SOURCE_DIR}/README.md ${CMAKE_SOURCE_DIR}/firmware/config/CONFIG.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT firmware)
# The kiosk's configuration and calibration (a conffile: an installer's edits survive upgrades).
install(FILES backreach.toml DESTINATION /etc/backreach COMPONENT firmware)
# The same file as the packaged defaults: what `run` starts on when /etc's copy does not load and no last
# good copy is kept yet (firmware/config/last_good.hpp). Not a conffile: upgrades replace it.
install(FILES backreach.toml DESTINATION share/backreach COMPONENT firmware)
install(FILES sim.toml DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples COMPONENT firmware)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/debian/conffiles "/etc/backreach/backreach.toml\n")

# Debian package maintainer scripts (create the user, reload udev and systemd, enable the service).
configure_file(postinst.in ${CMAKE_CURRENT_BINARY_DIR}/debian/postinst @ONLY)
configure_file(prerm.in ${CMAKE_CURRENT_BINARY_DIR}/debian/prerm @ONLY)

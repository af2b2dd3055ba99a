# Install layout of the files that belong to no layer (systemd units, docs) and the CPack
# settings of the Debian package (issue 8 item 5): cpack -G DEB in a release build. The
# layers install their own programs (scooter_add_executable INSTALL), config and worlds.
# Install with --prefix /usr for the FHS places of the unit (/usr/bin, /etc/scooterd).

# systemd: the unit, the user (sysusers.d), state and runtime directories (tmpfiles.d), and
# the udev rules for stable camera and CAN names.
install(FILES systemd/scooterd.service DESTINATION lib/systemd/system)
install(FILES systemd/scooterd.sysusers DESTINATION lib/sysusers.d RENAME scooterd.conf)
install(FILES systemd/scooterd.tmpfiles DESTINATION lib/tmpfiles.d RENAME scooterd.conf)
install(FILES systemd/99-scooterd.rules DESTINATION lib/udev/rules.d)

# Documentation (the unit's Documentation= points at README.md there).
install(FILES README.md docs/can-protocol.md docs/configuration.md docs/hardware.md
              docs/map-format.md docs/performance.md docs/recording-format.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
if(EXISTS ${PROJECT_SOURCE_DIR}/docs/testing.md)
  install(FILES docs/testing.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
endif()

# --- the Debian package ------------------------------------------------------------------
set(CPACK_PACKAGE_NAME scooterd)
set(CPACK_PACKAGE_VENDOR "scooterd")
set(CPACK_PACKAGE_CONTACT "scooterd maintainers <scooterd@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
# Install with DESTDIR into the staging tree and prefix /usr, so that the absolute /etc
# destination of the config lands inside the package, never on the build machine.
set(CPACK_SET_DESTDIR ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)  # what CPACK_SET_DESTDIR installs with
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# The shared libraries the programs link (Debian 12 package names).
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6 (>= 2.34), libstdc++6 (>= 12), libgcc-s1, libopencv-core406, libopencv-imgproc406, \
libopencv-imgcodecs406, libopencv-calib3d406, libgpiod2 (>= 1.6), libsystemd0, \
libspdlog1.10, libfmt9")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "systemd, can-utils")
# Maintainer scripts: create the user and directories; stop the service before removal.
# The config in /etc/scooterd is a conffile, so dpkg keeps a locally changed one.
set(scooter_deb_dir ${PROJECT_BINARY_DIR}/debian)
file(MAKE_DIRECTORY ${scooter_deb_dir})
file(WRITE ${scooter_deb_dir}/postinst [=[#!/bin/sh
# scooterd postinst: the user and the state/runtime directories, then tell systemd.
set -e
if [ "$1" = "configure" ]; then
  if command -v systemd-sysusers >/dev/null 2>&1; then
    systemd-sysusers scooterd.conf
  fi
  if command -v systemd-tmpfiles >/dev/null 2>&1; then
    systemd-tmpfiles --create scooterd.conf
  fi
  if [ -d /run/systemd/system ]; then
    systemctl daemon-reload || true
  fi
fi
exit 0
]=])
file(WRITE ${scooter_deb_dir}/prerm [=[#!/bin/sh
# scooterd prerm: stop the daemon (it commands zero speed and brake on SIGTERM).
set -e
if [ -d /run/systemd/system ] && [ "$1" = "remove" ]; then
  systemctl stop scooterd.service || true
fi
exit 0
]=])
file(WRITE ${scooter_deb_dir}/postrm [=[#!/bin/sh
# scooterd postrm: forget the removed unit. State in /var/lib/scooterd (maps) is kept.
set -e
if [ -d /run/systemd/system ]; then
  systemctl daemon-reload || true
fi
exit 0
]=])
file(WRITE ${scooter_deb_dir}/conffiles "/etc/scooterd/scooterd.toml\n")
file(CHMOD ${scooter_deb_dir}/postinst ${scooter_deb_dir}/prerm ${scooter_deb_dir}/postrm
     PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ
                 WORLD_EXECUTE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${scooter_deb_dir}/postinst ${scooter_deb_dir}/prerm ${scooter_deb_dir}/postrm
    ${scooter_deb_dir}/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)

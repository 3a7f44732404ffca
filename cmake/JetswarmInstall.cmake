# What `cmake --install` puts where (GNUInstallDirs), in two components that are also the two Debian packages
# CPack makes (`cpack -G DEB` in the build tree; docs/DEPLOY.md 8):
#   camera-pc  jetswarm-camera-pc: swarm-broker, swarm-vision, swarm-calibrate, swarm-record, swarm-dashboard,
#              swarm-foxglove, swarmctl, swarm-sim, their units, the service user, the docs and config examples
#   robot      jetswarm-robot: swarm-fw, its two units, the udev rule for /dev/i2c-N, its user, robot.example.toml
# Each program's jetswarm_program() (cmake/JetswarmPrograms.cmake: install, man page) is beside its
# add_executable, in the component above.
include(GNUInstallDirs)

# Relative to the prefix, like GNUInstallDirs' own: /usr/lib/systemd/system under the packages' /usr.
set(JETSWARM_SYSTEMD_UNITDIR "lib/systemd/system" CACHE STRING "where systemd units are installed (relative: to the prefix)")
set(JETSWARM_SYSUSERSDIR "lib/sysusers.d" CACHE STRING "where the sysusers.d file is installed")
set(JETSWARM_UDEVRULESDIR "lib/udev/rules.d" CACHE STRING "where the udev rule is installed")
set(JETSWARM_EXAMPLESDIR "${CMAKE_INSTALL_DATADIR}/jetswarm/examples")

# The units are templates in scripts/systemd: their ExecStart names the installed binary. They are filled in at
# install time, when the prefix is known (`cmake --install --prefix P`, CPack's /usr), straight into place.
function(jetswarm_install_units component)
  foreach(unit ${ARGN})
    install(CODE "
      set(CMAKE_INSTALL_FULL_BINDIR \"${CMAKE_INSTALL_BINDIR}\")
      if(NOT IS_ABSOLUTE \"\${CMAKE_INSTALL_FULL_BINDIR}\")
        set(CMAKE_INSTALL_FULL_BINDIR \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}\")
      endif()
      set(unit_path \"\${CMAKE_INSTALL_PREFIX}/${JETSWARM_SYSTEMD_UNITDIR}/${unit}\")
      message(STATUS \"Installing: \$ENV{DESTDIR}\${unit_path}\")
      configure_file(\"${PROJECT_SOURCE_DIR}/scripts/systemd/${unit}.in\" \"\$ENV{DESTDIR}\${unit_path}\" @ONLY)
      list(APPEND CMAKE_INSTALL_MANIFEST_FILES \"\${unit_path}\")"
      COMPONENT ${component})
  endforeach()
endfunction()

jetswarm_install_units(robot swarm-fw.service swarm-fw-motor-stop.service)
install(FILES scripts/systemd/60-jetswarm-i2c.rules DESTINATION ${JETSWARM_UDEVRULESDIR} COMPONENT robot)
install(FILES scripts/systemd/jetswarm-robot.sysusers.conf DESTINATION ${JETSWARM_SYSUSERSDIR}
        RENAME jetswarm-robot.conf COMPONENT robot)
install(FILES firmware/app/robot.example.toml DESTINATION ${JETSWARM_EXAMPLESDIR} COMPONENT robot)

if(NOT JETSWARM_FIRMWARE_ONLY)
  set(camera_pc_units swarm-broker.service swarm-dashboard.service swarm-foxglove.service swarm-record.service)
  if(JETSWARM_VISION)
    list(APPEND camera_pc_units swarm-vision@.service)
  endif()
  jetswarm_install_units(camera-pc ${camera_pc_units})
  install(FILES scripts/systemd/jetswarm-camera-pc.sysusers.conf DESTINATION ${JETSWARM_SYSUSERSDIR}
          RENAME jetswarm-camera-pc.conf COMPONENT camera-pc)
  install(FILES broker/broker.example.toml DESTINATION ${JETSWARM_EXAMPLESDIR} COMPONENT camera-pc)
  install(FILES README.md LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT camera-pc)
  install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT camera-pc FILES_MATCHING PATTERN "*.md"
          PATTERN "*.png")
  install(DIRECTORY python/examples/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/python-examples COMPONENT camera-pc
          FILES_MATCHING PATTERN "*.py")
endif()

# The Debian packages: one per component, dependencies from the binaries' shared libraries (dpkg-shlibdeps).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME jetswarm)
set(CPACK_PACKAGE_VENDOR "jetswarm")
set(CPACK_PACKAGE_CONTACT "jetswarm maintainers <jetswarm@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "a swarm of JetBots under overhead cameras")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_DEPENDS systemd)  # systemd-sysusers in postinst; the rest from dpkg-shlibdeps
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)  # xz takes most of the packaging time for about 30 % less
if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR STREQUAL "aarch64")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)  # the Jetsons' swarm-fw (dpkg would say the build PC's)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS OFF)       # static (docs/DEPLOY.md): it needs no library package
endif()
set(CPACK_DEBIAN_CAMERA-PC_PACKAGE_NAME jetswarm-camera-pc)
set(CPACK_DEBIAN_CAMERA-PC_DESCRIPTION "jetswarm on the camera PC: broker, vision, recorder, dashboard, Foxglove server, swarmctl, simulator")
set(CPACK_DEBIAN_CAMERA-PC_PACKAGE_RECOMMENDS "python3-zmq, python3-flatbuffers")
set(CPACK_DEBIAN_ROBOT_PACKAGE_NAME jetswarm-robot)
set(CPACK_DEBIAN_ROBOT_DESCRIPTION "jetswarm on a robot: swarm-fw, the firmware of one JetBot")
# postinst: the service user (systemd-sysusers), then systemd reads the units; no unit is enabled
# (the broker needs its config, a robot its bench test first: docs/DEPLOY.md).
foreach(component camera-pc robot)
  set(JETSWARM_SYSUSERS_FILE jetswarm-${component}.conf)
  configure_file(${PROJECT_SOURCE_DIR}/scripts/systemd/postinst.in ${PROJECT_BINARY_DIR}/deb/${component}/postinst @ONLY)
  file(CHMOD ${PROJECT_BINARY_DIR}/deb/${component}/postinst PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE
       GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  string(TOUPPER ${component} upper)
  set(CPACK_DEBIAN_${upper}_PACKAGE_CONTROL_EXTRA ${PROJECT_BINARY_DIR}/deb/${component}/postinst)
endforeach()
if(JETSWARM_FIRMWARE_ONLY)
  set(CPACK_COMPONENTS_ALL robot)
else()
  set(CPACK_COMPONENTS_ALL camera-pc robot)
endif()
include(CPack)

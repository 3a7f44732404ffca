# jetswarm_program(TARGET COMPONENT): installs one program into bin/ in its install component (camera-pc or
# robot, cmake/JetswarmInstall.cmake), with its man page, and lists it in the global property JETSWARM_PROGRAMS
# (the install tests read it: the one list of programs). Called beside each program's add_executable.
#
# The man page (section 1, gzipped) is made by scripts/lib/man-page (help2man) from the program's --help and
# --version when it is built. None when cross-compiling (the aarch64 swarm-fw does not run here; the host
# build's page is the same), with the sanitizers (that tree is never installed), or without help2man.
find_program(JETSWARM_HELP2MAN help2man)
if(NOT CMAKE_CROSSCOMPILING AND NOT JETSWARM_SANITIZE AND NOT JETSWARM_HELP2MAN)
  message(STATUS "help2man not found: no man pages (scripts/setup installs it)")
endif()

function(jetswarm_program target component)
  install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT ${component})
  set_property(GLOBAL APPEND PROPERTY JETSWARM_PROGRAMS ${target})
  if(CMAKE_CROSSCOMPILING OR JETSWARM_SANITIZE OR NOT JETSWARM_HELP2MAN)
    return()
  endif()
  set(page ${PROJECT_BINARY_DIR}/man/${target}.1.gz)
  add_custom_command(OUTPUT ${page}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/lib/man-page $<TARGET_FILE:${target}> ${page}
    DEPENDS ${target} ${PROJECT_SOURCE_DIR}/scripts/lib/man-page VERBATIM)
  add_custom_target(man-${target} ALL DEPENDS ${page})
  install(FILES ${page} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 COMPONENT ${component})
endfunction()

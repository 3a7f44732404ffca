# tests/install: `cmake --install` and the Debian packages (cmake/JetswarmInstall.cmake), from this build tree.
# Both read the programs this tree built: run them after the build (as every test is).
get_property(programs GLOBAL PROPERTY JETSWARM_PROGRAMS)  # every jetswarm_program(), in this tree
add_test(NAME "install: cmake --install into a prefix, every program runs --version there, the units name installed files"
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh prefix ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${PROJECT_VERSION} ${programs})
set_tests_properties("install: cmake --install into a prefix, every program runs --version there, the units name installed files"
  PROPERTIES TIMEOUT 60 LABELS release-only)  # the sanitizer stage's programs are the same install rules
add_test(NAME "install: cpack makes the jetswarm-camera-pc and jetswarm-robot .debs, their contents listed"
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh deb ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR} ${PROJECT_VERSION} ${programs})
set_tests_properties("install: cpack makes the jetswarm-camera-pc and jetswarm-robot .debs, their contents listed"
  PROPERTIES TIMEOUT 120 LABELS release-only SKIP_RETURN_CODE 77)

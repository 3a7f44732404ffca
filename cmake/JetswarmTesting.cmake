# add_jetswarm_test(NAME SOURCES file... [LIBS lib...] [LABELS label...] [TIMEOUT s])
# One doctest executable per library; each test case becomes a ctest entry (doctest_discover_tests).
include(${doctest_DIR}/doctest.cmake OPTIONAL RESULT_VARIABLE _doctest_cmake)

function(add_jetswarm_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE doctest::doctest ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    JETSWARM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    JETSWARM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  jetswarm_target(${name})
  if(JETSWARM_SANITIZE AND "release-only" IN_LIST T_LABELS)
    # The sanitizer stage never runs a release-only test (scripts/test: -LE release-only): not built there, and
    # not listed (a test from an executable never built would fail as NOT_BUILT). The target stays defined
    # for the callers' target_compile_definitions and add_dependencies.
    set_target_properties(${name} PROPERTIES EXCLUDE_FROM_ALL TRUE)
    return()
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  if(_doctest_cmake)
    doctest_discover_tests(${name} TEST_PREFIX "${name}: " PROPERTIES TIMEOUT ${T_TIMEOUT})
    if(T_LABELS)
      # Labels are set by a file ctest reads after the discovered tests: passed through doctest's
      # PROPERTIES, a list of labels ("system;release-only") lost every label after the first.
      set(labels_file "${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake")
      file(WRITE "${labels_file}"
           "if(${name}_TESTS)\n  set_tests_properties(\${${name}_TESTS} PROPERTIES LABELS \"${T_LABELS}\")\nendif()\n")
      set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${labels_file}")
    endif()
  else()
    add_test(NAME ${name} COMMAND ${name} --no-version)
    set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
  endif()
endfunction()

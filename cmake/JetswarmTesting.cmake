# add_jetswarm_test(NAME SOURCES file... [LIBS lib...] [LABELS label...] [TIMEOUT s])
# One doctest executable per library; each test case becomes a ctest entry.
include(${doctest_DIR}/doctest.cmake OPTIONAL RESULT_VARIABLE _doctest_cmake)

function(add_jetswarm_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE doctest::doctest ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    JETSWARM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    JETSWARM_BINARY_DIR="${PROJECT_BINARY_DIR}")
  jetswarm_target(${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  add_test(NAME ${name} COMMAND ${name} --no-version)
  set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()

# tests/demo: scripts/demo --keep-running against this tree's programs (the demo itself, to the goal, runs in
# scripts/test's aarch64 stage).
if(NOT TARGET swarm-broker OR NOT TARGET swarm-sim OR NOT TARGET swarm-fw OR NOT TARGET swarmctl OR NOT TARGET swarm-record)
  return()
endif()
add_test(NAME "demo: --keep-running stays up past the goal wait, swarmctl and Python reach it, SIGINT stops all"
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/keep_running_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties("demo: --keep-running stays up past the goal wait, swarmctl and Python reach it, SIGINT stops all"
  PROPERTIES TIMEOUT 120 LABELS "system;release-only")  # the whole system: alone; what it tests is the script

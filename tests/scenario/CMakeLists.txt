# tests/scenario: jetswarm::scenario's translation of a scenario into the operator's commands (the
# loader's own checks run in tests/sim with the shipped scenarios).
if(NOT TARGET jetswarm_scenario)
  return()
endif()
add_jetswarm_test(test_scenario SOURCES test_scenario.cpp LIBS jetswarm::scenario jetswarm::test_support)

# The scenario file (docs/SCENARIOS.md) loaded and checked, and turned into the operator's commands:
# what swarmctl needs of a scenario, without the simulator.
add_library(jetswarm_scenario STATIC scenario.cpp scenario_commands.cpp)
add_library(jetswarm::scenario ALIAS jetswarm_scenario)
target_include_directories(jetswarm_scenario PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_scenario PUBLIC jetswarm::model jetswarm::control jetswarm::config jetswarm::bus)
jetswarm_target(jetswarm_scenario)

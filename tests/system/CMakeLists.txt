# The whole system across processes (broker, world, three robots, swarmctl), faults included.
if(TARGET swarm-fw AND TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarmctl)
  add_jetswarm_test(test_system SOURCES test_system.cpp LIBS jetswarm::sim_world jetswarm::bus LABELS "system;slow"
                    TIMEOUT 180)
  target_compile_definitions(test_system PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                                 SWARM_FW_PATH="$<TARGET_FILE:swarm-fw>"
                                                 SWARM_SIM_PATH="$<TARGET_FILE:swarm-sim>"
                                                 SWARMCTL_PATH="$<TARGET_FILE:swarmctl>")
  add_dependencies(test_system swarm-broker swarm-fw swarm-sim swarmctl)
endif()

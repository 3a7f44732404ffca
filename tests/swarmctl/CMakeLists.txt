# tests/swarmctl: swarmctl as a process against a real swarm-broker on loopback, the test playing a
# robot that echoes what it receives; swarm-dashboard's command line.
if(NOT TARGET swarmctl OR NOT TARGET swarm-broker OR NOT TARGET swarm-dashboard)
  return()
endif()
add_jetswarm_test(test_swarmctl SOURCES test_swarmctl.cpp LIBS jetswarm::bus jetswarm::time jetswarm::test_support LABELS ctl TIMEOUT 120)
target_compile_definitions(test_swarmctl PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                                 SWARMCTL_PATH="$<TARGET_FILE:swarmctl>"
                                                 SWARM_DASHBOARD_PATH="$<TARGET_FILE:swarm-dashboard>")
add_dependencies(test_swarmctl swarm-broker swarmctl swarm-dashboard)

# tests/broker: swarm-broker in a thread and as a process, over loopback with ephemeral ports.
add_jetswarm_test(test_broker SOURCES test_broker.cpp LIBS jetswarm::broker jetswarm::bus LABELS broker TIMEOUT 180)
target_compile_definitions(test_broker PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>")
add_dependencies(test_broker swarm-broker)
add_jetswarm_test(test_broker_cli SOURCES test_broker_cli.cpp LIBS jetswarm::broker_cli jetswarm::config jetswarm::process)

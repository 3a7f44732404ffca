# tests/broker: swarm-broker in a thread and as a process, over loopback with ephemeral ports.
add_jetswarm_test(test_broker SOURCES test_broker.cpp test_broker_commands.cpp test_broker_process.cpp test_standby.cpp test_subscriber_stats.cpp allocation_counter.cpp LIBS jetswarm::broker jetswarm::bus jetswarm::bus_wire jetswarm::test_support LABELS broker TIMEOUT 180)
target_compile_definitions(test_broker PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>")
add_dependencies(test_broker swarm-broker)
add_jetswarm_test(test_broker_cli SOURCES test_broker_cli.cpp LIBS jetswarm::broker_cli jetswarm::config jetswarm::process)

# Under AddressSanitizer the memory-bound test is skipped (doctest::skip in test_broker_process.cpp: ASan's quarantine
# keeps freed memory resident), so discovery does not list it; this entry makes ctest report it as not run
# (Disabled) rather than leave it out silently.
if(JETSWARM_SANITIZE)
  set(asan_skipped "a stalled subscriber does not grow the broker's memory beyond its high-water marks")
  message(STATUS "test_broker: '${asan_skipped}' is skipped under AddressSanitizer (ctest: Not Run, Disabled)")
  # Named as discovery names the others (the space after the colon does not survive doctest's script).
  add_test(NAME "test_broker:${asan_skipped}" COMMAND test_broker "--test-case=${asan_skipped}" --no-skip)
  set_tests_properties("test_broker:${asan_skipped}" PROPERTIES DISABLED TRUE LABELS broker)
endif()

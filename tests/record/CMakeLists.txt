# tests/record: the MCAP writer/reader, the recorder, and swarm-record end to end (broker, bus
# publishers, SIGTERM, then @mcap/core under Node.js reads the file back).
add_jetswarm_test(test_mcap SOURCES test_mcap.cpp LIBS jetswarm::mcap jetswarm::record)

# End to end: needs swarm-broker and swarm-record built, node on PATH and the npm registry (the
# test installs @mcap/core into <build>/node once, and fails if it cannot).
add_jetswarm_test(test_record_e2e SOURCES test_record_e2e.cpp LIBS jetswarm::mcap jetswarm::bus jetswarm::test_support TIMEOUT 300)
target_compile_definitions(test_record_e2e PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                                   SWARM_RECORD_PATH="$<TARGET_FILE:swarm-record>")
add_dependencies(test_record_e2e swarm-broker swarm-record)

add_jetswarm_test(test_record_cli SOURCES test_record_cli.cpp LIBS jetswarm::record_cli jetswarm::process)

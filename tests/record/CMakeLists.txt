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

# The Foxglove channels (jetswarm::foxglove): the checked-in JSON Schemas are what @foxglove/schemas
# generates (shared/foxglove/generate-schemas --check), and a swarm-sim run --mcap validates against them
# (check_foxglove.mjs; the recording of test_record_e2e is checked the same way there). Node and the
# npm registry as test_record_e2e needs them (npm_install.sh, once per build dir).
add_test(NAME foxglove_schemas_checked_in
         COMMAND bash -c "bash '${CMAKE_CURRENT_SOURCE_DIR}/npm_install.sh' '${PROJECT_BINARY_DIR}/node' >/dev/null && node '${PROJECT_SOURCE_DIR}/shared/foxglove/generate-schemas' --check --modules '${PROJECT_BINARY_DIR}/node'")
set_tests_properties(foxglove_schemas_checked_in PROPERTIES TIMEOUT 300)
if(TARGET swarm-sim)
  add_test(NAME foxglove_sim_mcap COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/foxglove_sim_test.sh $<TARGET_FILE:swarm-sim>
                                          ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/node)
  set_tests_properties(foxglove_sim_mcap PROPERTIES TIMEOUT 300)
endif()

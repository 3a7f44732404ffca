# tests/bus: the codec and the client library over real sockets; the Python interop test; the
# decoder fuzz target (clang + libFuzzer, bounded run).
add_jetswarm_test(test_bus SOURCES test_codec.cpp test_client.cpp LIBS jetswarm::bus jetswarm::bus_wire TIMEOUT 60)

# Python interop: Debian's python3-zmq and python3-flatbuffers import only under /usr/bin/python3.
add_executable(bus_interop_peer interop_peer.cpp)
target_link_libraries(bus_interop_peer PRIVATE jetswarm::bus)
jetswarm_target(bus_interop_peer)
if(TARGET swarm-broker)
  add_test(NAME "test_bus: python interop through swarm-broker"
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_interop.py $<TARGET_FILE:swarm-broker>
            $<TARGET_FILE:bus_interop_peer>)
  set_tests_properties("test_bus: python interop through swarm-broker" PROPERTIES
    TIMEOUT 60 ENVIRONMENT "PYTHONPATH=${JETSWARM_BUS_PYTHON_DIR}")
  add_dependencies(bus_interop_peer jetswarm_bus_schema)
endif()

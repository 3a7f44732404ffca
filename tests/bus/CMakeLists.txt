# tests/bus: the codec and the client library over real sockets; the Python interop test; the
# decoder fuzz target (clang + libFuzzer, bounded run).
add_jetswarm_test(test_bus SOURCES test_codec.cpp test_client.cpp LIBS jetswarm::bus jetswarm::bus_wire TIMEOUT 60)

# tests/bus: the codec and the client library over real sockets; the Python interop test; the
# decoder fuzz target (clang + libFuzzer, bounded run).
add_jetswarm_test(test_bus SOURCES test_codec.cpp test_codec_external.cpp test_client.cpp test_fusion.cpp test_duplicates.cpp test_estop_latch.cpp test_id_table.cpp LIBS jetswarm::bus jetswarm::bus_wire jetswarm::test_support TIMEOUT 60)
find_package(nlohmann_json REQUIRED)
# fusion_vectors.json: the fusion rule's inputs and outputs, read here and by the Python port's test (tests/python).
target_compile_definitions(test_bus PRIVATE FUSION_VECTORS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/fusion_vectors.json")
target_link_libraries(test_bus PRIVATE nlohmann_json::nlohmann_json)

# Python interop: Debian's python3-zmq and python3-flatbuffers import only under /usr/bin/python3.
add_executable(bus_interop_peer interop_peer.cpp)
target_link_libraries(bus_interop_peer PRIVATE jetswarm::bus)
jetswarm_target(bus_interop_peer)
if(TARGET swarm-broker)
  add_test(NAME "test_bus: python interop through swarm-broker"
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_interop.py $<TARGET_FILE:swarm-broker>
            $<TARGET_FILE:bus_interop_peer>)
  set_tests_properties("test_bus: python interop through swarm-broker" PROPERTIES
    TIMEOUT 60 ENVIRONMENT "PYTHONPATH=${PROJECT_SOURCE_DIR}/python")  # the checked-in flatc code (python/generate-wire --check)
  add_dependencies(bus_interop_peer jetswarm_bus_schema)
endif()

# Fuzzing the decoders: libFuzzer needs clang, while the main build uses g++, so the fuzz binary
# is compiled by a custom command from the codec's own sources (which need no ZeroMQ or spdlog).
# The fuzzer is built by clang with its own ASan and UBSan, whichever tree builds it: the sanitizer tree has no
# second copy to build or run (it ran the same 60 s twice in scripts/test).
if(JETSWARM_SANITIZE)
  return()
endif()
add_executable(bus_fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(bus_fuzz_seeds PRIVATE jetswarm::bus)
jetswarm_target(bus_fuzz_seeds)

find_program(JETSWARM_CLANGXX NAMES clang++ clang++-14)
set(fuzz_test "test_bus: fuzz the decoders (libFuzzer, 1000000 runs)")
if(JETSWARM_CLANGXX)
  set(fuzz_bin ${CMAKE_CURRENT_BINARY_DIR}/fuzz_decode)
  set(bus_dir ${PROJECT_SOURCE_DIR}/shared/bus)
  set(fuzz_codec ${bus_dir}/codec.cpp ${bus_dir}/codec_encode.cpp ${bus_dir}/codec_external.cpp ${bus_dir}/topics.cpp
                 ${bus_dir}/duplicates.cpp)
  add_custom_command(
    OUTPUT ${fuzz_bin}
    COMMAND ${JETSWARM_CLANGXX} -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
            -I${bus_dir}/include -I${PROJECT_SOURCE_DIR}/shared/geometry/include
            -I${PROJECT_SOURCE_DIR}/shared/result/include -I${JETSWARM_BUS_GENERATED_DIR}
            -isystem /usr/include/eigen3
            ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_decode.cpp ${fuzz_codec} -o ${fuzz_bin}
    DEPENDS fuzz_decode.cpp ${fuzz_codec} ${bus_dir}/codec_checks.hpp ${bus_dir}/include/jetswarm/bus/messages.hpp ${bus_dir}/include/jetswarm/bus/duplicates.hpp
            ${PROJECT_SOURCE_DIR}/shared/result/include/jetswarm/result.hpp
            ${JETSWARM_BUS_GENERATED_DIR}/jetswarm_generated.h
    COMMENT "clang++ -fsanitize=fuzzer fuzz_decode")
  add_custom_target(bus_fuzz_decode ALL DEPENDS ${fuzz_bin})
  add_dependencies(bus_fuzz_decode jetswarm_bus_schema)
  set(corpus ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
  # A fresh corpus from the seeds each run, a fixed seed, a bounded number of runs and a time cap.
  add_test(NAME ${fuzz_test}
    COMMAND sh -c "rm -rf '${corpus}' && mkdir -p '${corpus}' && '$<TARGET_FILE:bus_fuzz_seeds>' '${corpus}' && \
'${fuzz_bin}' -runs=1000000 -max_total_time=60 -seed=1 -max_len=4096 -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix='${CMAKE_CURRENT_BINARY_DIR}/fuzz-' '${corpus}'")
  set_tests_properties(${fuzz_test} PROPERTIES TIMEOUT 150 LABELS "fuzz")
else()
  add_test(NAME ${fuzz_test} COMMAND sh -c "echo 'clang++ not found: fuzz test skipped'; exit 77")
  set_tests_properties(${fuzz_test} PROPERTIES SKIP_RETURN_CODE 77)
endif()

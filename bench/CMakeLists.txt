# bench/: the benchmark programs behind scripts/bench* (never timed tests; figures in docs/PERFORMANCE.md).
find_package(benchmark REQUIRED)

# scripts/bench: the control step and the in-process simulator (Google Benchmark).
add_executable(bench_control control_bench.cpp poses_bench.cpp)
target_link_libraries(bench_control PRIVATE jetswarm::sim jetswarm::control jetswarm::fw_app benchmark::benchmark)
jetswarm_target(bench_control)

# scripts/bench-broker: direct PUB->SUB, zmq_proxy and swarm-broker side by side.
add_executable(swarm-broker-bench broker_bench.cpp)
target_link_libraries(swarm-broker-bench PRIVATE jetswarm::broker jetswarm::log jetswarm::time jetswarm::process CLI11::CLI11)
jetswarm_target(swarm-broker-bench)

# scripts/bench-vision: the camera pipeline on rendered frames.
if(JETSWARM_VISION)
  add_executable(swarm-vision-bench vision_bench.cpp)
  target_link_libraries(swarm-vision-bench PRIVATE jetswarm::vision jetswarm::log jetswarm::process CLI11::CLI11
                                                   opencv_imgcodecs)
  target_include_directories(swarm-vision-bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/vision)  # scene.hpp
  jetswarm_target(swarm-vision-bench)
endif()

# scripts/bench-e2e: rates and one-hop latency seen by one more subscriber of a running system.
add_executable(swarm-bus-probe bus_probe.cpp)
target_link_libraries(swarm-bus-probe PRIVATE jetswarm::bus jetswarm::time jetswarm::process CLI11::CLI11)
jetswarm_target(swarm-bus-probe)

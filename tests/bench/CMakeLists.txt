# Google Benchmark programs (run by scripts/bench, never as timed tests).
find_package(benchmark REQUIRED)
add_executable(bench_control bench_control.cpp)
target_link_libraries(bench_control PRIVATE jetswarm::sim jetswarm::control benchmark::benchmark)
jetswarm_target(bench_control)

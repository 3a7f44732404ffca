# swarmctl: the operator's command line (reads scenario files through jetswarm::sim; checks commands
# with the dashboard's jetswarm::command_checks; the broker itself never links control code).
add_executable(swarmctl swarmctl.cpp)
target_link_libraries(swarmctl PRIVATE jetswarm::bus jetswarm::command_checks jetswarm::sim jetswarm::log jetswarm::process jetswarm::time CLI11::CLI11)
jetswarm_target(swarmctl)

# swarmctl: the operator's command line. jetswarm_swarmctl is its commands: checked with the
# dashboard's jetswarm::command_checks, delivered with jetswarm::command_delivery (as the dashboard
# delivers), scenario files read with jetswarm::scenario (not the simulator).
add_library(jetswarm_swarmctl STATIC src/commands.cpp src/deliver.cpp src/drive.cpp src/monitor.cpp src/command_line.cpp)
add_library(jetswarm::swarmctl ALIAS jetswarm_swarmctl)
target_include_directories(jetswarm_swarmctl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_swarmctl PUBLIC jetswarm::bus jetswarm::command_checks CLI11::CLI11
                      PRIVATE jetswarm::command_delivery jetswarm::model jetswarm::scenario jetswarm::geometry jetswarm::log
                              jetswarm::process jetswarm::time)
jetswarm_target(jetswarm_swarmctl)

add_executable(swarmctl main.cpp)
target_link_libraries(swarmctl PRIVATE jetswarm::swarmctl jetswarm::process CLI11::CLI11)
jetswarm_target(swarmctl)
jetswarm_program(swarmctl camera-pc)

# sim/: swarm-sim, the firmware's own robot host (firmware/app RobotApp) on simulated robots.
find_package(nlohmann_json REQUIRED)

# One floor for both modes (floor.cpp: the World); the robots on it are swarm-fw's RobotApp and send what
# swarm-fw's sim board sends (drivers::sim_board_wheels, pure: no I2C is linked for it).
add_subdirectory(scenario)
add_library(jetswarm_sim STATIC floor.cpp robot_host.cpp simulator.cpp lockstep.cpp metrics.cpp stuck.cpp report.cpp)
add_library(jetswarm::sim ALIAS jetswarm_sim)
target_include_directories(jetswarm_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_sim PUBLIC jetswarm::scenario jetswarm::control jetswarm::robot_host jetswarm::config jetswarm::bus
                      PRIVATE jetswarm::drivers nlohmann_json::nlohmann_json)
jetswarm_target(jetswarm_sim)

# World mode: the floor and the camera for real swarm-fw processes, over the bus.
add_library(jetswarm_sim_world STATIC world.cpp bus_report.cpp cli.cpp lockstep_server.cpp foxglove_mcap.cpp)
add_library(jetswarm::sim_world ALIAS jetswarm_sim_world)
target_link_libraries(jetswarm_sim_world PUBLIC jetswarm::sim jetswarm::bus CLI11::CLI11 PRIVATE jetswarm::fw_config jetswarm::foxglove jetswarm::log jetswarm::mcap jetswarm::process jetswarm::time)
target_compile_definitions(jetswarm_sim_world PRIVATE JETSWARM_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_run.py")
jetswarm_target(jetswarm_sim_world)
# --render: frames drawn and detected by the vision library (sim may use vision/, never the reverse).
if(JETSWARM_VISION)
  target_sources(jetswarm_sim_world PRIVATE rendered_camera.cpp)
  target_link_libraries(jetswarm_sim_world PRIVATE jetswarm::vision)
  target_compile_definitions(jetswarm_sim_world PUBLIC JETSWARM_WITH_RENDER=1)
endif()

add_executable(swarm-sim main.cpp)
target_link_libraries(swarm-sim PRIVATE jetswarm::sim_world jetswarm::process)
jetswarm_target(swarm-sim)
jetswarm_program(swarm-sim camera-pc)

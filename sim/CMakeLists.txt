# sim/: swarm-sim, the same control code (firmware/control) on simulated robots.
find_package(nlohmann_json REQUIRED)

add_library(jetswarm_sim STATIC scenario.cpp simulator.cpp report.cpp)
add_library(jetswarm::sim ALIAS jetswarm_sim)
target_include_directories(jetswarm_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_sim PUBLIC jetswarm::control jetswarm::config PRIVATE nlohmann_json::nlohmann_json)
jetswarm_target(jetswarm_sim)

# World mode: the floor and the camera for real swarm-fw processes, over the bus.
add_library(jetswarm_sim_world STATIC world.cpp bus_report.cpp)
add_library(jetswarm::sim_world ALIAS jetswarm_sim_world)
target_link_libraries(jetswarm_sim_world PUBLIC jetswarm::sim jetswarm::bus PRIVATE jetswarm::log)
jetswarm_target(jetswarm_sim_world)

add_executable(swarm-sim main.cpp)
target_link_libraries(swarm-sim PRIVATE jetswarm::sim jetswarm::sim_world jetswarm::mcap jetswarm::log CLI11::CLI11)
target_compile_definitions(swarm-sim PRIVATE JETSWARM_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_run.py")
jetswarm_target(swarm-sim)

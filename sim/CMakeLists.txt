# sim/: swarm-sim, the same control code (firmware/control) on simulated robots.
find_package(nlohmann_json REQUIRED)

add_library(jetswarm_sim STATIC scenario.cpp simulator.cpp report.cpp)
add_library(jetswarm::sim ALIAS jetswarm_sim)
target_include_directories(jetswarm_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_sim PUBLIC jetswarm::control jetswarm::config PRIVATE nlohmann_json::nlohmann_json)
jetswarm_target(jetswarm_sim)

add_executable(swarm-sim main.cpp)
target_link_libraries(swarm-sim PRIVATE jetswarm::sim jetswarm::log CLI11::CLI11)
target_compile_definitions(swarm-sim PRIVATE JETSWARM_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_run.py")
jetswarm_target(swarm-sim)

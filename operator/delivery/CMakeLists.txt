# Commands in flight until every robot echoes them: one implementation for swarm-dashboard and swarmctl.
find_package(nlohmann_json REQUIRED)
add_library(jetswarm_command_delivery STATIC tracker.cpp engages_seen.cpp)
add_library(jetswarm::command_delivery ALIAS jetswarm_command_delivery)
target_include_directories(jetswarm_command_delivery PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_command_delivery PUBLIC jetswarm::bus PRIVATE nlohmann_json::nlohmann_json)
jetswarm_target(jetswarm_command_delivery)

# tests/delivery: jetswarm::command_delivery without a socket (swarmctl's use of it over real sockets:
# tests/swarmctl).
if(NOT TARGET jetswarm_command_delivery)
  return()
endif()
find_package(nlohmann_json REQUIRED)
add_jetswarm_test(test_command_delivery SOURCES test_command_delivery.cpp
                  LIBS jetswarm::command_delivery nlohmann_json::nlohmann_json)

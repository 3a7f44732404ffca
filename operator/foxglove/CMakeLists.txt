# swarm-foxglove: the bus live in Foxglove (the Foxglove WebSocket protocol, read-only). The channels are
# jetswarm::foxglove's (the one conversion swarm-record's Foxglove channels use too); the access rules and
# --listen are the dashboard's (jetswarm::dashboard_access).
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)
# Debian's libwebsocketpp-dev and libasio-dev (standalone Asio), header-only.
find_path(JETSWARM_WEBSOCKETPP_INCLUDE websocketpp/server.hpp REQUIRED)
find_path(JETSWARM_ASIO_INCLUDE asio.hpp REQUIRED)

# The WebSocket transport alone: websocketpp 0.8 does not compile as C++20 (constructors spelled as
# template-ids), so this one file is C++17 behind a plain interface (transport.hpp).
add_library(jetswarm_foxglove_transport STATIC src/transport.cpp)
target_include_directories(jetswarm_foxglove_transport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(jetswarm_foxglove_transport SYSTEM PRIVATE ${JETSWARM_WEBSOCKETPP_INCLUDE} ${JETSWARM_ASIO_INCLUDE})
target_compile_definitions(jetswarm_foxglove_transport PRIVATE ASIO_STANDALONE)
set_target_properties(jetswarm_foxglove_transport PROPERTIES CXX_STANDARD 17)
target_link_libraries(jetswarm_foxglove_transport PUBLIC Threads::Threads)
jetswarm_target(jetswarm_foxglove_transport)

# The protocol, the flow rules (rate limit, slow clients) and the server; testable without a browser.
add_library(jetswarm_foxglove_live STATIC src/protocol.cpp src/flow.cpp src/server.cpp)
add_library(jetswarm::foxglove_live ALIAS jetswarm_foxglove_live)
target_include_directories(jetswarm_foxglove_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_foxglove_live PUBLIC jetswarm::bus jetswarm::foxglove jetswarm::dashboard_access jetswarm::serving
                      PRIVATE jetswarm_foxglove_transport jetswarm::time spdlog::spdlog nlohmann_json::nlohmann_json)
jetswarm_target(jetswarm_foxglove_live)

add_library(jetswarm_foxglove_cli STATIC src/cli.cpp)
add_library(jetswarm::foxglove_cli ALIAS jetswarm_foxglove_cli)
target_link_libraries(jetswarm_foxglove_cli PUBLIC jetswarm::foxglove_live jetswarm::serving CLI11::CLI11
                      PRIVATE jetswarm::command_checks jetswarm::log jetswarm::process)
jetswarm_target(jetswarm_foxglove_cli)

add_executable(swarm-foxglove main.cpp)
target_link_libraries(swarm-foxglove PRIVATE jetswarm::foxglove_cli jetswarm::process)
jetswarm_target(swarm-foxglove)
jetswarm_program(swarm-foxglove camera-pc)

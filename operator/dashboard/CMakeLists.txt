# swarm-dashboard: the operator's web page. jetswarm_dashboard is the server (validation, access,
# coalescing; commands confirmed through jetswarm::command_delivery; testable without a browser); the
# page (dashboard/web/, plain JavaScript modules, no build step) is compiled into the library as bytes.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)  # Debian's libcpp-httplib-dev (0.11); GLOBAL: tests use it too
find_package(nlohmann_json REQUIRED)

set(web_files index.html app.js map.js plots.js table.js style.css favicon.svg)
list(JOIN web_files "," web_files_arg)  # a ';' would split the command line
set(web_paths ${web_files})
list(TRANSFORM web_paths PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/web/)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/assets.cpp -DWEB_DIR=${CMAKE_CURRENT_SOURCE_DIR}/web
          -DFILES=${web_files_arg} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${web_paths} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "embed dashboard/web"
  VERBATIM)

# The rules every operator tool checks its commands with (the dashboard here, swarmctl too).
add_library(jetswarm_command_checks STATIC checks/commands.cpp)
add_library(jetswarm::command_checks ALIAS jetswarm_command_checks)
target_include_directories(jetswarm_command_checks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/checks/include)
target_link_libraries(jetswarm_command_checks PUBLIC jetswarm::bus PRIVATE jetswarm::model)
# (checks/cli.hpp is header-only and needs CLI11 in whoever includes it.)
jetswarm_target(jetswarm_command_checks)

# Who may watch or command (the token rules) and the --listen address: every operator server's
# (swarm-dashboard's, swarm-foxglove's), without the dashboard's HTTP server.
add_library(jetswarm_dashboard_access STATIC src/access.cpp src/listen.cpp)
add_library(jetswarm::dashboard_access ALIAS jetswarm_dashboard_access)
target_include_directories(jetswarm_dashboard_access PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_dashboard_access PUBLIC jetswarm::result)
jetswarm_target(jetswarm_dashboard_access)

add_library(jetswarm_dashboard STATIC src/validate.cpp src/live_state.cpp src/server.cpp src/door.cpp src/fd_stream.cpp
                                      src/connection_threads.cpp
                                      ${CMAKE_CURRENT_BINARY_DIR}/assets.cpp)
add_library(jetswarm::dashboard ALIAS jetswarm_dashboard)
target_include_directories(jetswarm_dashboard PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_dashboard PUBLIC jetswarm::bus jetswarm::dashboard_access jetswarm::serving jetswarm::command_checks jetswarm::command_delivery
                             nlohmann_json::nlohmann_json
                      PRIVATE jetswarm::model jetswarm::time spdlog::spdlog
                              PkgConfig::HTTPLIB)
jetswarm_target(jetswarm_dashboard)

# swarm-dashboard's command line (options, their checks, serving until a signal); main.cpp only registers it.
add_library(jetswarm_dashboard_cli STATIC src/cli.cpp)
add_library(jetswarm::dashboard_cli ALIAS jetswarm_dashboard_cli)
target_link_libraries(jetswarm_dashboard_cli PUBLIC jetswarm::dashboard jetswarm::serving CLI11::CLI11 PRIVATE jetswarm::log jetswarm::process)
jetswarm_target(jetswarm_dashboard_cli)

add_executable(swarm-dashboard main.cpp)
target_link_libraries(swarm-dashboard PRIVATE jetswarm::dashboard_cli jetswarm::process)
jetswarm_target(swarm-dashboard)
jetswarm_program(swarm-dashboard camera-pc)

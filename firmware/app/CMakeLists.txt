# firmware/app: swarm-fw. The commands live in jetswarm_fw_cli (tested); main.cpp only lists them.
add_library(jetswarm_fw_cli STATIC
  robot_config.cpp
  motor_hardware.cpp
  sd_notify.cpp
  bench.cpp
  cli.cpp)
add_library(jetswarm::fw_cli ALIAS jetswarm_fw_cli)
target_include_directories(jetswarm_fw_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_fw_cli PUBLIC jetswarm::drivers jetswarm::config jetswarm::log jetswarm::process CLI11::CLI11)
target_compile_definitions(jetswarm_fw_cli PRIVATE JETSWARM_VERSION="${PROJECT_VERSION}")
jetswarm_target(jetswarm_fw_cli)

# A robot's config file: one table of keys for the loader, the writer (swarm-sim world) and docs/CONFIG.md.
add_library(jetswarm_fw_config STATIC run_config.cpp)
add_library(jetswarm::fw_config ALIAS jetswarm_fw_config)
target_link_libraries(jetswarm_fw_config PUBLIC jetswarm::fw_cli jetswarm::control jetswarm::bus)
jetswarm_target(jetswarm_fw_config)

# The control loop: RobotApp (bus messages -> control::RobotController -> state) and `swarm-fw run`.
add_library(jetswarm_fw_app STATIC robot_app.cpp run.cpp static_endpoint.cpp calibrate.cpp)
add_library(jetswarm::fw_app ALIAS jetswarm_fw_app)
target_include_directories(jetswarm_fw_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_fw_app PUBLIC jetswarm::fw_cli jetswarm::fw_config jetswarm::control jetswarm::bus jetswarm::calibration
                                             PRIVATE jetswarm::model jetswarm::time)
jetswarm_target(jetswarm_fw_app)

add_executable(swarm-fw main.cpp)
target_link_libraries(swarm-fw PRIVATE jetswarm::fw_cli jetswarm::fw_app)
jetswarm_target(swarm-fw)
install(TARGETS swarm-fw RUNTIME DESTINATION bin)

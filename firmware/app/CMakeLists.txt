# firmware/app: swarm-fw. The commands live in libraries (tested); main.cpp only lists them.

# A robot's [board] table, the command line's overrides of it (GlobalOptions) and the motor board it opens.
add_library(jetswarm_fw_board STATIC robot_config.cpp global_options.cpp motor_hardware.cpp)
add_library(jetswarm::fw_board ALIAS jetswarm_fw_board)
target_include_directories(jetswarm_fw_board PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_fw_board PUBLIC jetswarm::drivers jetswarm::config)
jetswarm_target(jetswarm_fw_board)

# The command line (global options, parse and run) and the bench-test commands: i2c, motor, battery.
add_library(jetswarm_fw_cli STATIC bench.cpp cli.cpp)
add_library(jetswarm::fw_cli ALIAS jetswarm_fw_cli)
target_link_libraries(jetswarm_fw_cli PUBLIC jetswarm::fw_board jetswarm::log jetswarm::process CLI11::CLI11)
jetswarm_target(jetswarm_fw_cli)

# A robot's config file: [robot], [bus], [board], and the tables of jetswarm::model's keys.
add_library(jetswarm_fw_config STATIC run_config.cpp)
add_library(jetswarm::fw_config ALIAS jetswarm_fw_config)
target_link_libraries(jetswarm_fw_config PUBLIC jetswarm::fw_board jetswarm::model jetswarm::bus)
jetswarm_target(jetswarm_fw_config)

# The robot host: RobotApp (bus messages -> control::RobotController -> state), when it steps and whose
# states it takes. No sockets, clock or I2C: swarm-fw's loop and `swarm-sim run` both host it.
add_library(jetswarm_robot_host STATIC robot_app.cpp robot_app_external.cpp state_interest.cpp)
add_library(jetswarm::robot_host ALIAS jetswarm_robot_host)
target_include_directories(jetswarm_robot_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_robot_host PUBLIC jetswarm::model jetswarm::control jetswarm::bus)
jetswarm_target(jetswarm_robot_host)

# The control loop around it: the wheels it drives, its watchdog and supervisor, and the commands `run`
# and `calibrate`.
add_library(jetswarm_fw_app STATIC
  robot_wheels.cpp
  mode_log.cpp
  watchdog.cpp
  run.cpp
  supervise.cpp
  sd_notify.cpp
  static_endpoint.cpp
  calibrate.cpp)
add_library(jetswarm::fw_app ALIAS jetswarm_fw_app)
target_link_libraries(jetswarm_fw_app PUBLIC jetswarm::robot_host jetswarm::fw_cli jetswarm::fw_config jetswarm::control jetswarm::bus jetswarm::calibration
                                             PRIVATE jetswarm::time)
jetswarm_target(jetswarm_fw_app)

add_executable(swarm-fw main.cpp)
target_link_libraries(swarm-fw PRIVATE jetswarm::fw_cli jetswarm::fw_app)
jetswarm_target(swarm-fw)
jetswarm_program(swarm-fw robot)

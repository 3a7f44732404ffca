# tests/fw: swarm-fw's config loader and the bench CLI as a user meets it (dry run, trace, exit codes).
add_jetswarm_test(test_fw SOURCES test_robot_config.cpp test_sd_notify.cpp test_robot_app.cpp test_run_config.cpp test_mode_log.cpp test_external.cpp
  LIBS jetswarm::fw_cli jetswarm::fw_app jetswarm::test_support LABELS fw)
if(TARGET swarm-fw)
  add_test(NAME swarm_fw_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:swarm-fw>
                                     ${PROJECT_SOURCE_DIR})
  set_tests_properties(swarm_fw_cli PROPERTIES TIMEOUT 60 LABELS fw)
endif()

# swarm-fw, swarm-broker and the test as three processes on loopback.
if(TARGET swarm-fw AND TARGET swarm-broker)
  add_jetswarm_test(test_fw_process SOURCES test_fw_process.cpp LIBS jetswarm::bus jetswarm::control jetswarm::time jetswarm::test_support LABELS fw
                    TIMEOUT 60)
  target_compile_definitions(test_fw_process PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                                     SWARM_FW_PATH="$<TARGET_FILE:swarm-fw>")
  add_dependencies(test_fw_process swarm-broker swarm-fw)
endif()

# The e-stop across a standby pair (issue 30): two swarm-broker processes, the firmware's RobotApp as the robot.
if(TARGET swarm-broker)
  add_jetswarm_test(test_estop_order SOURCES test_estop_order.cpp LIBS jetswarm::fw_app jetswarm::bus jetswarm::time
                    jetswarm::test_support LABELS system TIMEOUT 120)
  target_compile_definitions(test_estop_order PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>")
  add_dependencies(test_estop_order swarm-broker)
endif()

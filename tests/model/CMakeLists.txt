# tests/model: jetswarm::model's table, the robot applying it to cmd/params, and the formation command's
# translation.
add_jetswarm_test(test_model SOURCES test_params.cpp test_formation_command.cpp
                  LIBS jetswarm::model jetswarm::fw_app jetswarm::control)

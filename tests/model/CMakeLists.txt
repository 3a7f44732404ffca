# tests/model: jetswarm::model's table, and the robot applying it to cmd/params.
add_jetswarm_test(test_model SOURCES test_params.cpp LIBS jetswarm::model jetswarm::fw_app jetswarm::control)

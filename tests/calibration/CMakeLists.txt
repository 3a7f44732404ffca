# tests/calibration: the wheel calibration programme and fit against the simulator's World on a simulated
# clock (with its motor model), the calibration file, and open-loop straight runs before and after.
if(TARGET jetswarm_sim_world)
  add_jetswarm_test(test_calibration SOURCES test_calibration.cpp
                    LIBS jetswarm::calibration jetswarm::sim jetswarm::sim_world jetswarm::control TIMEOUT 300)
endif()
# swarm-fw's side (its own binary: the sim world and swarm-fw's CLI both define a signal handler symbol).
add_jetswarm_test(test_run_calibration SOURCES test_run_calibration.cpp LIBS jetswarm::calibration jetswarm::fw_app
                  LABELS fw)

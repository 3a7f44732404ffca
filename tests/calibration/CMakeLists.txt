# tests/calibration: the wheel calibration programme and fit against the simulator's World on a simulated
# clock (with its motor model), the calibration file, and open-loop straight runs before and after.
if(TARGET jetswarm_sim_world)
  # With swarm-fw's side (test_run_calibration.cpp): one binary since one stop-signal handler serves both.
  add_jetswarm_test(test_calibration SOURCES test_calibration.cpp test_run_calibration.cpp
                    LIBS jetswarm::calibration jetswarm::sim jetswarm::sim_world jetswarm::control jetswarm::fw_app
                    TIMEOUT 300)
endif()

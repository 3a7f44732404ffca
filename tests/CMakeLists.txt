# One doctest executable per library; the simulator's scenario tests run the shipped scenarios.
#
# Labels that decide where a test runs (scripts/test):
#   system        starts the whole system (broker, world, robots): every stage runs these alone, after
#                 the others, so they never share the 2 cores with another test.
#   release-only  its point is timing (a loop keeping up in real time: rendered camera, drops and jitter)
#                 or it drives a browser, or it is a swarm-scale run (test_sim_scale): a Debug + ASan build on a shared core cannot show that, so the
#                 sanitizer stage leaves it to the release stage. Lifetimes and faults of the real
#                 processes (tests/system/test_system.cpp) run under the sanitizers too.
add_subdirectory(support)  # the helpers the tests below link (jetswarm::test_support)
add_jetswarm_test(test_control
  SOURCES control/test_main.cpp control/test_wheels.cpp control/test_tracking.cpp
          control/test_limit_cycle.cpp control/test_formation.cpp control/test_robot.cpp
          control/test_safety.cpp control/test_right_of_way.cpp
  LIBS jetswarm::control)
add_jetswarm_test(test_config SOURCES config/test_config.cpp LIBS jetswarm::config)
add_jetswarm_test(test_process SOURCES process/test_process.cpp LIBS jetswarm::process jetswarm::config jetswarm::log CLI11::CLI11)

if(NOT JETSWARM_FIRMWARE_ONLY)
  if(TARGET jetswarm_sim)
    add_jetswarm_test(test_sim SOURCES sim/test_sim.cpp sim/test_world_config.cpp sim/test_floor.cpp sim/test_lockstep.cpp
                      LIBS jetswarm::sim jetswarm::sim_world jetswarm::fw_config jetswarm::test_support TIMEOUT 600)
    if(TARGET jetswarm_vision)  # the rendered cameras' swarm-vision configs (test_world_config.cpp)
      target_link_libraries(test_sim PRIVATE jetswarm::vision)
    endif()
    add_jetswarm_test(test_sim_cli SOURCES sim/test_sim_cli.cpp LIBS jetswarm::sim_world jetswarm::log jetswarm::process)
    # The swarm-scale scenarios (30 and 100 robots for minutes): 20 s in release, far longer under the
    # sanitizers, which add nothing to code test_sim already runs there; so release only.
    add_jetswarm_test(test_sim_scale SOURCES sim/test_sim_scale.cpp LIBS jetswarm::sim LABELS "release-only" TIMEOUT 600)
  endif()
endif()
foreach(part model foxglove bus broker drivers fw calibration vision cross deploy system record scenario dashboard delivery swarmctl python install demo)
  if(JETSWARM_FIRMWARE_ONLY AND NOT part MATCHES "^(drivers|fw|cross|deploy)$")
    continue()  # a firmware-only (cross) build has only the firmware's tests
  endif()
  if(part STREQUAL "vision" AND NOT JETSWARM_VISION)
    continue()
  endif()
  add_subdirectory(${part})
endforeach()

if(TARGET swarm-sim)
  add_test(NAME swarm_sim_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sim/cli_test.sh $<TARGET_FILE:swarm-sim>
                                      ${PROJECT_SOURCE_DIR})
  set_tests_properties(swarm_sim_cli PROPERTIES TIMEOUT 120)
endif()
# The plotter swarm-sim runs (Debian's matplotlib): fixed figure sizes and per-group legends at 100 robots.
if(NOT JETSWARM_FIRMWARE_ONLY AND EXISTS /usr/bin/python3)
  add_test(NAME plot_run COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/sim/plot_test.py ${PROJECT_SOURCE_DIR}/sim)
  set_tests_properties(plot_run PROPERTIES TIMEOUT 120)
endif()


# Guards the test harness itself: no test case name that ctest's discovery would split.
add_test(NAME test_names COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_test_names.sh)

# The dependency rules between the libraries (cmake/JetswarmLayers.cmake) catch a forbidden link.
if(NOT JETSWARM_FIRMWARE_ONLY)
  add_subdirectory(layout)
endif()

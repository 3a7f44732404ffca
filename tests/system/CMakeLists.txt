# The whole system across processes (broker, world, three robots, swarmctl), faults included.
# test_system: process lifetimes and faults; runs in every stage, alone (label system).
# test_system_timing: the loop keeping up with a degraded or rendered camera in real time; its point is
# timing, so it runs in the release stage only (label release-only; see tests/CMakeLists.txt).
if(TARGET swarm-fw AND TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarmctl)
  foreach(t test_system test_system_timing test_cameras)
    if(t STREQUAL "test_system" OR t STREQUAL "test_cameras")
      set(labels system)
    else()
      set(labels "system;release-only")
    endif()
    add_jetswarm_test(${t} SOURCES ${t}.cpp LIBS jetswarm::sim_world jetswarm::bus jetswarm::time jetswarm::test_support LABELS "${labels}" TIMEOUT 180)
    target_compile_definitions(${t} PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                            SWARM_FW_PATH="$<TARGET_FILE:swarm-fw>"
                                            SWARM_SIM_PATH="$<TARGET_FILE:swarm-sim>"
                                            SWARMCTL_PATH="$<TARGET_FILE:swarmctl>")
    add_dependencies(${t} swarm-broker swarm-fw swarm-sim swarmctl)
    if(TARGET swarm-vision)  # the rendered cameras' separate swarm-vision processes (System's vision_processes)
      target_compile_definitions(${t} PRIVATE SWARM_VISION_PATH="$<TARGET_FILE:swarm-vision>")
      add_dependencies(${t} swarm-vision)
    endif()
  endforeach()
endif()

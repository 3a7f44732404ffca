# tests/python: the Python API (python/, docs/PYTHON.md) under Debian's /usr/bin/python3 (python3-zmq and
# python3-flatbuffers import only there), run by pytest (Debian's python3-pytest; the tests are unittest
# classes, which pytest collects), against the real C++ processes.
if(NOT EXISTS /usr/bin/python3)
  return()
endif()
set(pytest /usr/bin/python3 -m pytest -q -p no:cacheprovider -s)  # -s: FAULT_ROW lines reach the log
set(py_env "PYTHONPATH=${PROJECT_SOURCE_DIR}/python" "JETSWARM_BUILD=${PROJECT_BINARY_DIR}" "PYTHONDONTWRITEBYTECODE=1")

# One source of truth: the checked-in python/jetswarm/wire must be what flatc makes of jetswarm.fbs.
if(TARGET flatbuffers::flatc)
  set(flatc $<TARGET_FILE:flatbuffers::flatc>)
else()
  set(flatc ${JETSWARM_FLATC})
endif()
add_test(NAME "python: the checked-in wire code is flatc's of jetswarm.fbs"
  COMMAND sh ${PROJECT_SOURCE_DIR}/python/generate-wire --check)
set_tests_properties("python: the checked-in wire code is flatc's of jetswarm.fbs" PROPERTIES
  TIMEOUT 30 ENVIRONMENT "FLATC=${flatc}")

# The fusion rule's Python port against the C++ one: both read tests/bus/fusion_vectors.json (test_bus checks the C++).
add_test(NAME "python: fusion of several cameras gives the C++ rule's outputs (shared vectors)"
  COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_fusion.py)
set_tests_properties("python: fusion of several cameras gives the C++ rule's outputs (shared vectors)" PROPERTIES
  TIMEOUT 60 ENVIRONMENT "${py_env}")

# Your own controller without the C++: the transforms, every argument check of external/set_velocities/step/
# get_poses, and what step() sends and how it paces (a socket bound where the broker's frontend would be).
add_test(NAME "python: external control's checks, transforms and steps"
  COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_external.py)
set_tests_properties("python: external control's checks, transforms and steps" PROPERTIES
  TIMEOUT 60 ENVIRONMENT "${py_env}")

# The lock-step simulator from Python: jetswarm.simulate over swarm-sim lockstep, and the examples in it.
if(TARGET swarm-sim)
  add_test(NAME "python: the lock-step simulator runs a user's controller and the examples, deterministically"
    COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_lockstep.py)
  set_tests_properties("python: the lock-step simulator runs a user's controller and the examples, deterministically"
    PROPERTIES TIMEOUT 300 LABELS "release-only" ENVIRONMENT "${py_env}")
endif()

# The bounds the operator's C++ checks apply, printed for test_checks.py (the Python API's table must equal them).
if(TARGET jetswarm_command_checks)
  find_package(nlohmann_json REQUIRED)
  add_executable(checks_table checks_table.cpp)
  target_link_libraries(checks_table PRIVATE jetswarm::command_checks jetswarm::model jetswarm::geometry
                                             nlohmann_json::nlohmann_json)
  jetswarm_target(checks_table)
endif()
if(TARGET swarm-broker AND TARGET checks_table)
  add_test(NAME "python: argument checks refuse bad input by name, with the C++ checks' bounds"
    COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_checks.py)
  set_tests_properties("python: argument checks refuse bad input by name, with the C++ checks' bounds" PROPERTIES
    TIMEOUT 60 LABELS "system;release-only" ENVIRONMENT "${py_env}")  # starts a broker: run alone
endif()

if(TARGET swarm-broker AND TARGET bus_interop_peer)
  add_test(NAME "python: codec round trips and C++ interop through swarm-broker"
    COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_codec.py)
  set_tests_properties("python: codec round trips and C++ interop through swarm-broker" PROPERTIES
    TIMEOUT 120 LABELS "system;release-only" ENVIRONMENT "${py_env}")  # starts processes: run alone; Python under test, not the C++: once
endif()

# The whole system (broker, swarm-sim world, three swarm-fw) driven through the API, and the examples.
if(TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarm-fw)
  add_test(NAME "python: end to end with broker, world and three swarm-fw"
    COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_system.py)
  set_tests_properties("python: end to end with broker, world and three swarm-fw" PROPERTIES
    TIMEOUT 600 LABELS "system;release-only" ENVIRONMENT "${py_env}")
endif()

# Your own controller through the real processes (issue 36): broker, world, three swarm-fw on the sim board; a
# velocity followed, the timeout, two robots head-on kept apart, the e-stop over a flood of steps; then the two
# examples (external_head_on.py, rendezvous.py) against a fresh system (about 20 s in all).
if(TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarm-fw)
  add_test(NAME "python: your own controller through broker, world and three swarm-fw"
    COMMAND ${pytest} ${CMAKE_CURRENT_SOURCE_DIR}/test_system_external.py)
  set_tests_properties("python: your own controller through broker, world and three swarm-fw" PROPERTIES
    TIMEOUT 180 LABELS "system;release-only" ENVIRONMENT "${py_env}")
endif()

# The install of README.md and docs/PYTHON.md, offline, in a fresh venv: imports, the project's version, nothing
# written into the checkout.
add_test(NAME "python: pip install of python/ imports"
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pip_install_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
set_tests_properties("python: pip install of python/ imports" PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

# The e-stop matrix (issue 30): two brokers, the world, three swarm-fw, and swarmctl, the Python API and the
# dashboard as operators with clocks an hour off (faketime), through every pair of the factors' levels
# (tests/python/estop_matrix.py --help). Release only: its cases are waits on real processes; the sanitizer
# stage runs the e-stop's own tests (test_estop_order, test_estop_latch) and the broker's under ASan.
if(TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarm-fw AND TARGET swarmctl AND TARGET swarm-dashboard)
  add_test(NAME "e-stop matrix: two brokers killed and powered up in every order, files kept deleted or corrupt, operators 1 h off, robots restarted"
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/estop_matrix.py --cases ci)
  set_tests_properties("e-stop matrix: two brokers killed and powered up in every order, files kept deleted or corrupt, operators 1 h off, robots restarted" PROPERTIES
    TIMEOUT 900 LABELS "system;release-only" ENVIRONMENT "${py_env}" SKIP_RETURN_CODE 77)
endif()

# A downlink too slow for the bus (issue 33 item 5): broker, world and swarmctl in one network namespace, three
# swarm-fw in another, a veth pair between them capped by a tbf qdisc; the robots stop stale and drive again
# when the cap is lifted (tests/python/capped_link.py --help). Needs root: skipped (77) without.
if(TARGET swarm-broker AND TARGET swarm-sim AND TARGET swarm-fw AND TARGET swarmctl)
  set(capped_link "capped link: a downlink below the bus's rate stops every robot stale, and they drive again when it is lifted")
  add_test(NAME "${capped_link}" COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/capped_link.py
                                         --build ${PROJECT_BINARY_DIR})
  set_tests_properties("${capped_link}" PROPERTIES TIMEOUT 120 LABELS "system;release-only" SKIP_RETURN_CODE 77
                                                 ENVIRONMENT "${py_env}")
endif()

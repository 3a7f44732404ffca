cmake_minimum_required(VERSION 3.22)
project(jetswarm VERSION 0.1.0 LANGUAGES CXX)

# Table of contents: shared/ (what every part links), firmware/ (swarm-fw and its control library),
# sim/ (swarm-sim), broker/ (swarm-broker, swarm-record), vision/ (swarm-vision), operator/ (swarmctl,
# swarm-dashboard), bench/ (the benchmark programs).
# Dependency rules are in docs/ARCHITECTURE.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(JETSWARM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# Off for users and packagers (a new compiler's false positive must not break their build); scripts/test,
# and so CI, turns it on.
option(JETSWARM_WERROR "Treat warnings as errors" OFF)
option(JETSWARM_BENCHMARKS "Build the Google Benchmark programs" ON)
option(JETSWARM_FIRMWARE_ONLY "Build only shared/ and firmware/ (the cross build)" OFF)
# vision/ needs OpenCV; without it: no swarm-vision, swarm-calibrate or swarm-sim --render (scripts/test's
# sanitizer stage leaves it out: its cost there is OpenCV's, which the sanitizers do not instrument).
option(JETSWARM_VISION "Build vision/ (swarm-vision, swarm-calibrate, swarm-sim --render)" ON)

include(cmake/JetswarmWarnings.cmake)
include(GNUInstallDirs)  # every program's install(TARGETS); the rest of the install: cmake/JetswarmInstall.cmake
include(cmake/JetswarmPrograms.cmake)  # jetswarm_program(): a program's install, man page and place in the list

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(doctest REQUIRED)
include(cmake/JetswarmTesting.cmake)  # after doctest: it uses doctest_discover_tests

enable_testing()

add_subdirectory(shared)
add_subdirectory(firmware)
if(NOT JETSWARM_FIRMWARE_ONLY)
  if(JETSWARM_VISION)
    add_subdirectory(vision)  # before sim/: swarm-sim --render links it
  endif()
  add_subdirectory(sim)
  add_subdirectory(broker)
  add_subdirectory(operator)
  if(JETSWARM_BENCHMARKS)
    add_subdirectory(bench)
  endif()
endif()
add_subdirectory(tests)

include(cmake/JetswarmLayers.cmake)
jetswarm_check_layers()
include(cmake/JetswarmInstall.cmake)  # units, configs, docs, and the Debian packages (CPack)

# A tree that breaks one rule of cmake/JetswarmLayers.cmake through a library in between (control ->
# helper -> bus): configuring it must fail and name the chain (tests/layout/CMakeLists.txt).
cmake_minimum_required(VERSION 3.22)
project(jetswarm_layers_forbidden LANGUAGES NONE)
add_library(jetswarm_bus INTERFACE)
add_library(jetswarm::bus ALIAS jetswarm_bus)
add_library(helper INTERFACE)
target_link_libraries(helper INTERFACE jetswarm::bus)
add_library(jetswarm_control INTERFACE)
target_link_libraries(jetswarm_control INTERFACE helper)
include(${JETSWARM_SOURCE_DIR}/cmake/JetswarmLayers.cmake)
jetswarm_check_layers()

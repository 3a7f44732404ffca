# firmware/control: pure control laws (geometry + Eigen only: no ZeroMQ, no I2C, no clock, no OpenCV).
add_library(jetswarm_control STATIC
  control/wheels.cpp
  control/tracking.cpp
  control/limit_cycle.cpp
  control/formation.cpp
  control/leader.cpp
  control/robot.cpp
  control/safety.cpp
  control/stall.cpp
  control/turn_limit.cpp
  control/right_of_way.cpp)
add_library(jetswarm::control ALIAS jetswarm_control)
target_include_directories(jetswarm_control PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/control/include)
target_link_libraries(jetswarm_control PUBLIC jetswarm::geometry jetswarm::result)
jetswarm_target(jetswarm_control)

add_subdirectory(drivers)
add_subdirectory(calibration)
add_subdirectory(app)

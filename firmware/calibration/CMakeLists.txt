# firmware/calibration: the wheel calibration programme and its fit (swarm-fw calibrate). Pure: time and
# poses come through calibration::Rig, so the same code drives the real board, the sim board, and the
# simulator's World in a test. Depends on geometry (Eigen) and the drivers' WheelCalibration; the
# calibration file is read with jetswarm::config. No bus, no clock.
add_library(jetswarm_calibration STATIC fit.cpp programme.cpp calibration_file.cpp)
add_library(jetswarm::calibration ALIAS jetswarm_calibration)
target_include_directories(jetswarm_calibration PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_calibration PUBLIC jetswarm::geometry jetswarm::drivers jetswarm::config)
jetswarm_target(jetswarm_calibration)

# vision/: swarm-vision (overhead camera -> robot poses and obstacles) and swarm-calibrate, over the
# jetswarm_vision library that the simulator's rendered mode also links. OpenCV from Debian.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs videoio highgui aruco)

add_library(jetswarm_vision STATIC
  src/camera.cpp src/config.cpp src/render.cpp src/pipeline.cpp src/scene.cpp src/tag_blobs.cpp src/coarse_pass.cpp
  src/tag_search.cpp src/tracker.cpp src/obstacle_detector.cpp src/aruco_detector.cpp src/calibration.cpp src/capture.cpp
  src/frame_stream.cpp src/tag_set.cpp src/tag_visibility.cpp src/obstacle_bound.cpp)
add_library(jetswarm::vision ALIAS jetswarm_vision)
target_include_directories(jetswarm_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# bus_wire: the generated schema code for the frame stream's header (frame_stream.cpp).
# OpenCV's imported targets carry their include directory as SYSTEM, so -Werror does not reach its headers.
target_link_libraries(jetswarm_vision
  PUBLIC jetswarm::bus jetswarm::geometry jetswarm::time opencv_core opencv_imgproc opencv_calib3d opencv_videoio
  PRIVATE jetswarm::config jetswarm::bus_wire opencv_aruco opencv_imgcodecs spdlog::spdlog)
jetswarm_target(jetswarm_vision)

# The two command lines (options, checks and commands), so that tests reach them without a process.
add_library(jetswarm_vision_cli STATIC src/cli_vision.cpp src/cli_calibrate.cpp src/display.cpp)
add_library(jetswarm::vision_cli ALIAS jetswarm_vision_cli)
target_link_libraries(jetswarm_vision_cli
  PUBLIC jetswarm::vision CLI11::CLI11
  PRIVATE jetswarm::config jetswarm::log jetswarm::process opencv_highgui opencv_imgcodecs opencv_aruco)
jetswarm_target(jetswarm_vision_cli)

add_executable(swarm-vision apps/swarm_vision.cpp)
target_link_libraries(swarm-vision PRIVATE jetswarm::vision_cli jetswarm::process)
jetswarm_target(swarm-vision)
jetswarm_program(swarm-vision camera-pc)

add_executable(swarm-calibrate apps/swarm_calibrate.cpp)
target_link_libraries(swarm-calibrate PRIVATE jetswarm::vision_cli jetswarm::process)
jetswarm_target(swarm-calibrate)
jetswarm_program(swarm-calibrate camera-pc)

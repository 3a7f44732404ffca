# tests/vision: the vision library on frames it renders itself (known camera, poses and lighting),
# calibration on rendered chessboards, and swarm-vision publishing through a real swarm-broker.
add_jetswarm_test(test_vision
  SOURCES test_main.cpp test_pipeline.cpp test_camera.cpp test_config.cpp test_capture.cpp test_cli.cpp
          test_frame_stream.cpp test_occlusion.cpp test_identity.cpp
  LIBS jetswarm::vision jetswarm::vision_cli jetswarm::process opencv_imgcodecs
  LABELS vision TIMEOUT 300)

# swarm-vision, swarm-broker and the test as three processes on loopback.
if(TARGET swarm-broker)
  find_package(nlohmann_json REQUIRED)  # reads --poses-out
  add_jetswarm_test(test_vision_process SOURCES test_process.cpp LIBS jetswarm::vision jetswarm::bus jetswarm::test_support opencv_imgcodecs opencv_calib3d
                    nlohmann_json::nlohmann_json
                    LABELS vision TIMEOUT 120)
  target_compile_definitions(test_vision_process PRIVATE SWARM_BROKER_PATH="$<TARGET_FILE:swarm-broker>"
                                                         SWARM_VISION_PATH="$<TARGET_FILE:swarm-vision>"
                                                         SWARM_CALIBRATE_PATH="$<TARGET_FILE:swarm-calibrate>")
  add_dependencies(test_vision_process swarm-broker swarm-vision swarm-calibrate)
endif()

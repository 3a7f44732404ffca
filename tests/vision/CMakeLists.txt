# tests/vision: the vision library on frames it renders itself (known camera, poses and lighting),
# calibration on rendered chessboards, and swarm-vision publishing through a real swarm-broker.
add_jetswarm_test(test_vision
  SOURCES test_main.cpp test_pipeline.cpp test_camera.cpp
  LIBS jetswarm::vision
  LABELS vision TIMEOUT 300)

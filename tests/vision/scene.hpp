// The tests' known world: a 1280x720 camera with real distortion, 2.6 m above a 2.5 m x 2 m arena
// and slightly tilted, three robots with 5 cm tags at 0.10 m, two obstacles.
#pragma once

#include <string>

#include "jetswarm/vision/camera.hpp"
#include "jetswarm/vision/config.hpp"

namespace jetswarm::vision::test {

inline constexpr double kArenaW_m = 2.5;
inline constexpr double kArenaH_m = 2.0;

inline CameraModel camera_720p() {
  CameraModel c;
  c.camera_matrix = cv::Matx33d(820.0, 0.0, 641.3, 0.0, 818.5, 358.7, 0.0, 0.0, 1.0);
  c.distortion = {-0.28, 0.09, 0.0008, -0.0005, -0.01};  // a typical wide USB lens: strong barrel
  c.image_size = {1280, 720};
  return c;
}

inline FloorFrame floor_frame() { return FloorFrame::looking_down(1.25, 1.0, 2.6, 0.035, -0.026); }

inline const char* kConfigText = R"(
[tags]
diameter_m = 0.05
spacing_m = 0.07
height_m = 0.10

[[robots]]
id = 1
front = "red"
back = "blue"

[[robots]]
id = 2
front = "yellow"
back = "magenta"

[[robots]]
id = 3
front = "orange"
back = "cyan"

[obstacles]
color = "green"
)";

inline VisionConfig config(const std::string& extra = "") {
  auto r = parse_vision_config(std::string(kConfigText) + extra, "test.toml");
  if (!r) throw std::runtime_error(r.error().message);
  return r.value();
}

}  // namespace jetswarm::vision::test

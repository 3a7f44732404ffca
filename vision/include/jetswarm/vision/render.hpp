// Draws camera frames of the arena from known poses: the tests' ground truth and the simulator's
// --render mode. Each pixel is traced back through the camera model (distortion included) to the
// plane it sees and supersampled, so edges are anti-aliased the way a real sensor integrates them.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <span>

#include "jetswarm/vision/camera.hpp"
#include "jetswarm/vision/config.hpp"

namespace jetswarm::vision {

/// A robot to draw: axle centre and heading in the floor frame.
struct RenderedRobot {
  std::uint16_t id = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  bool front_tag_visible = true;  // false draws the robot with that tag covered (tests)
  bool back_tag_visible = true;
};

/// An obstacle to draw: a cylinder of the obstacle colour standing on the floor, its top at
/// height_m, its side wall a darker shade of the same colour (seen in perspective: the wall shows on
/// the side facing the point under the camera). RenderOptions::obstacle_walls = false draws only
/// the top disc, floating (a marker on top of a post of another colour). An obstacle taller than the
/// robots' tops hides what of them lies behind it as seen from the camera.
struct RenderedObstacle {
  double x_m = 0.0;
  double y_m = 0.0;
  double radius_m = 0.0;
  double height_m = -1.0;  // < 0: RenderOptions::obstacle_height_m
};

/// How a robot's top looks: two colour tags or one ArUco marker.
struct RobotLook {
  cv::Vec3b front_bgr{40, 40, 215};
  cv::Vec3b back_bgr{200, 90, 30};
  int aruco_id = -1;  // >= 0: draw this marker instead of the colour tags
};

struct RenderOptions {
  std::map<std::uint16_t, RobotLook> looks;  // robots not listed are drawn as bare tops
  TagGeometry tags;
  double body_radius_m = 0.08;
  cv::Vec3b floor_bgr{165, 170, 172};
  cv::Vec3b body_bgr{45, 45, 48};
  cv::Vec3b obstacle_bgr{70, 170, 40};
  double obstacle_height_m = 0.0;
  bool obstacle_walls = true;        // draw the side walls down to the floor
  double obstacle_wall_shade = 0.7;  // the walls' brightness relative to the top (lit from above)
  double blur_sigma_px = 0.0;        // optics: Gaussian blur
  double noise_sigma = 0.0;          // sensor noise, grey levels (0..255)
  double lighting_gain = 1.0;        // the whole scene brighter or darker
  double lighting_gradient = 0.0;    // brightness changes linearly by this fraction from left to right edge
  std::uint64_t seed = 1;            // noise generator seed
  int supersampling = 4;             // samples per pixel along each axis

  /// Looks, tag geometry, body and obstacle settings from a vision config (what the pipeline expects).
  static RenderOptions from_config(const VisionConfig& config);
};

/// Renders frames for one camera. Building it traces every pixel's ray once (about 0.1-0.4 s at
/// 1280x720); keep one and call render() per frame. Not thread-safe (it caches a noise bank): one
/// Renderer per thread.
class Renderer {
 public:
  Renderer(const CameraModel& camera, const FloorFrame& floor);
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;

  /// A BGR frame (CV_8UC3, camera.image_size) of the floor, obstacles and robots.
  cv::Mat render(std::span<const RenderedRobot> robots, std::span<const RenderedObstacle> obstacles,
                 const RenderOptions& options) const;

  /// A planar chessboard (squares_x by squares_y squares of square_m, a white margin of one square)
  /// at pose (rvec, tvec) in the camera frame, on a mid-grey background: for calibration tests.
  cv::Mat render_chessboard(int squares_x, int squares_y, double square_m, const cv::Vec3d& rvec, const cv::Vec3d& tvec,
                            const RenderOptions& options) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-off convenience: builds a Renderer and renders one frame.
cv::Mat render_frame(const CameraModel& camera, const FloorFrame& floor, std::span<const RenderedRobot> robots,
                     std::span<const RenderedObstacle> obstacles, const RenderOptions& options);

}  // namespace jetswarm::vision

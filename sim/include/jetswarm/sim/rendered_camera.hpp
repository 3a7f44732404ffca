// swarm-sim world --render: instead of adding noise to the truth, draw each camera frame (arena,
// colour tags or ArUco markers at their height, obstacles, lens distortion, blur, sensor noise) and run the
// real vision pipeline on it, so the loop frame -> detection -> pose -> broker -> firmware -> wheels -> world
// is closed through everything the real system runs. Several cameras (issue 16): one RenderedCamera, with its
// own intrinsics, pose and floor calibration and its own pipeline (what one swarm-vision runs), per camera.
// With --frames-bind the world only renders, and each camera's frames go to its own swarm-vision process,
// configured by write_vision_config (the same config the in-process pipeline runs).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/result.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

/// The scenario's extent (robot starts, goals, path waypoints, obstacles), with a margin: what the cameras
/// must cover. {x0, y0, x1, y1}, metres.
std::array<double, 4> render_extent(const Scenario& scenario);

/// The cameras --render draws: the scenario's [[cameras]], or the generated grid of [camera] count (1: one
/// camera, 2: side by side along the extent's longer axis, 4: 2 x 2), each cell's view reaching overlap_m
/// into its neighbours'. One camera without [[cameras]] is the 1280x720 camera of one-camera scenarios.
std::vector<SimCamera> render_cameras(const Scenario& scenario);

class RenderedCamera {
 public:
  /// Camera `camera` of the scenario; the tags are sized for the coarsest of `all` (one set of tags for
  /// every camera): colour tag pairs for up to 6 robots, ArUco markers beyond. Throws std::runtime_error when
  /// the scenario cannot be drawn.
  RenderedCamera(const Scenario& scenario, const SimCamera& camera, const std::vector<SimCamera>& all);
  /// The scenario's one camera (render_cameras(scenario)[0]).
  explicit RenderedCamera(const Scenario& scenario);
  ~RenderedCamera();

  /// Renders the true poses and runs the pipeline: the frame this camera's swarm-vision would have published.
  bus::Poses capture(const bus::Poses& truth);
  /// Renders the true poses only (a new buffer each call): the frame --frames-bind sends to swarm-vision.
  cv::Mat render(const bus::Poses& truth);
  /// Frames rendered so far (the last frame's frame_seq).
  std::uint64_t frames() const;
  /// Writes this camera's complete swarm-vision config into `dir`: camera_<id>.toml (the config the
  /// in-process pipeline parses, with [camera] source, calibration and floor and [bus] frontend added),
  /// camera_<id>.yml (the intrinsics) and floor_<id>.yml (the floor calibration, calibration_error_m off
  /// like the in-process pipeline's), through vision's own writers. Returns the .toml's path.
  jetswarm::Result<std::string> write_vision_config(const std::string& dir, const std::string& source,
                                                    const std::string& frontend) const;
  /// The pipeline's obstacle list after the last capture, and whether it changed.
  bus::Obstacles obstacles() const;
  bool obstacles_changed() const;
  double last_process_time_s() const;
  double last_render_time_s() const;
  std::string describe() const;  // camera placement, for the log
  int id() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace jetswarm::sim

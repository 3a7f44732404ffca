// swarm-sim world --render: instead of adding noise to the truth, draw each camera frame (arena,
// colour tags at their height, obstacles, lens distortion, blur, sensor noise) and run the real
// vision pipeline on it, so the loop frame -> detection -> pose -> broker -> firmware -> wheels -> world
// is closed through everything the real system runs.
#pragma once

#include <memory>
#include <string>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

class RenderedCamera {
 public:
  /// A 1280x720 camera with a wide lens's distortion, looking down on the scenario's extent (robot
  /// starts, goals, obstacles, with a margin) from the height that fits it. Up to 6 robots (colour
  /// tag pairs). Throws std::runtime_error when the scenario cannot be drawn.
  explicit RenderedCamera(const Scenario& scenario);
  ~RenderedCamera();

  /// Renders the true poses and runs the pipeline: the frame swarm-vision would have published.
  bus::Poses capture(const bus::Poses& truth);
  /// The pipeline's obstacle list after the last capture, and whether it changed.
  bus::Obstacles obstacles() const;
  bool obstacles_changed() const;
  double last_process_time_s() const;
  double last_render_time_s() const;
  std::string describe() const;  // camera placement, for the log

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace jetswarm::sim

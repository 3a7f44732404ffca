// Whether a robot that should move makes progress, from its camera poses (docs/CONTROL.md, "Stalls").
#pragma once

#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

struct StallParams {
  // Stalled: no progress for this long while the law should move the robot.
  double after_s = 5.0;
  // Progress: the camera pose moved this far or turned this much since the last progress. Both are beyond
  // what camera noise fakes between two frames (5 mm / 0.5 deg: 4 sigma of a difference), and a 100-robot
  // wedge's leader turning at its limit (0.017 rad/s) passes the turn in 3 s.
  double min_travel_m = 0.03;
  double min_turn_rad = 0.05;
  double max_gap_s = 1.0;  // steps further apart than this (the robot was stopped meanwhile) start afresh
};

/// Progress-based stall detection. Pure: the caller passes time and the pose the camera saw.
class StallMonitor {
 public:
  explicit StallMonitor(StallParams params = {}) : params_(params) {}

  /// One step: `should_move` says whether the law is driving the robot (a leader with a task under way).
  /// Returns whether the robot is stalled now.
  bool update(double time_s, const Pose2& seen, bool should_move);
  bool stalled() const { return stalled_; }
  /// Stalls since construction (each counted once, when detected).
  int count() const { return count_; }
  /// How long the robot has gone without progress while it should move (0 when it need not).
  double without_progress_s(double time_s) const { return anchored_ ? time_s - anchor_time_s_ : 0.0; }

 private:
  StallParams params_;
  bool anchored_ = false;
  Pose2 anchor_;
  double anchor_time_s_ = 0.0;
  double last_time_s_ = 0.0;
  bool stalled_ = false;
  int count_ = 0;
};

}  // namespace jetswarm::control

#include "jetswarm/control/stall.hpp"

#include <cmath>

namespace jetswarm::control {

bool StallMonitor::update(double time_s, const Pose2& seen, bool should_move) {
  const bool progress =
      anchored_ && ((seen.position() - anchor_.position()).norm() > params_.min_travel_m ||
                    std::abs(wrap_angle(seen.heading_rad - anchor_.heading_rad)) > params_.min_turn_rad);
  // A gap in the updates (stopped, stale or e-stopped meanwhile) starts afresh: the time was not the law's.
  const bool gap = time_s - last_time_s_ > params_.max_gap_s;
  last_time_s_ = time_s;
  if (!should_move || !anchored_ || progress || gap) {
    anchored_ = should_move;
    anchor_ = seen;
    anchor_time_s_ = time_s;
    stalled_ = false;
    return false;
  }
  if (!stalled_ && time_s - anchor_time_s_ > params_.after_s) {
    stalled_ = true;
    ++count_;
  }
  return stalled_;
}

}  // namespace jetswarm::control

// Progress-based stalls of followers (issue 31 item 7): a follower out of its place whose error does not
// shrink is stuck, whatever its wheels do (spinning in place, or pushing against the safety filter) and
// whether or not its leader still moves.
#pragma once

#include <vector>

#include "jetswarm/sim/simulator.hpp"

namespace jetswarm::sim {

struct StuckParams {
  double out_of_place_m = 0.10;  // a follower farther than this from its target point should close in
  double progress_m = 0.02;      // ... and makes progress when its error shrinks this much
  double stuck_after_s = 5.0;    // without progress this long: stuck (listed in stuck_robots)
};

/// The longest time each follower spent out of place without progress (from when, and how long), for
/// every follower whose longest such time exceeds stuck_after_s, by id.
std::vector<Metrics::StuckRobot> stuck_followers(const std::vector<Sample>& samples, const StuckParams& p = {});

}  // namespace jetswarm::sim

// Groups that meet (issue 31 item 3): a group's leader yields to the robots of every group with the right of
// way by slowing so that its formation's front reaches the band those robots sweep across its path only once
// they have left it (speed scheduling), and holds at that band's edge if it must. Pure: poses and velocities in.
#pragma once

#include <limits>
#include <optional>
#include <span>
#include <string_view>

#include "jetswarm/control/formation.hpp"
#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

struct YieldParams {
  double range_m = 8.0;            // other groups' robots within this of the leader are seen; 0 = off
  double horizon_s = 120.0;        // their straight-line motion is predicted this far ahead
  double margin_m = 0.15;          // kept between the two formations' bodies, along and across the path
  double min_speed_mps = 0.02;     // slower robots are not waited for (a stopped robot would be waited on forever)
  double min_crossing_rad = 0.35;  // robots moving within this of parallel to the path (head-on, overtaking) are left
                                   // to the filter: slowing does not let them past
};

/// Right of way between two groups: the group whose name sorts first has it. Names are unique (a formation
/// defines its group), so of two different groups exactly one yields, and the order has no cycles: the
/// first group among those that meet never waits.
inline bool has_right_of_way(std::string_view group, std::string_view other) { return group < other; }

/// Another group's robot as a leader sees it: its position and its velocity (heading and applied speed).
struct CrossingRobot {
  int id = 0;
  Vec2 position_m;
  Vec2 velocity_mps;
};

struct YieldLimit {
  double speed_mps = std::numeric_limits<double>::infinity();  // the leader's forward speed may not exceed this
  std::optional<int> yielding_to;                              // the robot that sets the limit
};

/// Whether a robot first seen at `r` (in range) comes across the path of a leader at `leader` whose band is
/// `fp` + margin wide: outside the band and moving into it, not within min_crossing_rad of parallel. A robot
/// first seen in the band (a group met head-on, or one overtaken) is not: slowing does not let it past, and
/// its robots, deflected by the filter, would hold the leader while they pass through its formation. The
/// leader decides once per robot (while it stays in range), so a deflected robot never changes class.
bool comes_across(const Pose2& leader, const Footprint& fp, const CrossingRobot& r, const YieldParams& p);

/// The speed a leader at `leader` (its formation's footprint `fp` behind and beside it, its front `ahead_m`
/// in front of its axle) may drive at, forward on its heading at up to `speed_mps`, so that none of
/// `priority` (robots of groups with the right of way) is in its path's band when its front gets there.
/// A robot that will have crossed before the formation's tail gets there at `speed_mps` is not waited for;
/// one whose band the front has entered deeper than margin_m is passed (stopping there would block it).
YieldLimit yield_limit(const Pose2& leader, const Footprint& fp, double ahead_m, double speed_mps,
                       std::span<const CrossingRobot> priority, const YieldParams& p);

}  // namespace jetswarm::control

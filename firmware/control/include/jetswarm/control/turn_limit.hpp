// How fast a formation's leader may turn, and how it turns when that rate is below what its drive performs
// in place (docs/CONTROL.md, "Turning a wide formation").
#pragma once

#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

struct TurnLimit {
  double max_turn_radps = 0.0;   // the formation's limit (its outermost follower can follow)
  double wheel_floor_mps = 0.0;  // the slowest wheel speed the drive performs, with a margin
  double half_separation_m = 0.06;
  // Turn on an arc only when the target is farther than this many arc radii: a target nearer than the arc's
  // diameter beside the leader may lie inside the circle it would drive, so there it turns in place instead.
  double arc_clearance_radii = 2.0;
};

struct LimitedTurn {
  Twist twist;
  bool limited = false;  // the turn was slowed to the limit (curvature kept)
  bool on_arc = false;   // ... and drives forward so that its slower wheel reaches the floor
  bool raised = false;   // ... or was sped up on its curvature until its faster wheel reaches the floor
};

/// The law's `cmd` at most at the formation's turn rate, slowed on the same curvature. When that leaves both
/// wheels below the floor (a wide formation turning in place: +-2.9 mm/s for a 30-robot wedge, under the
/// drive's 5 mm/s stop, so it never moved) the leader drives an arc instead, at the limit rate with its
/// slower wheel at the floor (radius r + floor / w; forward unless the law reverses). A target within
/// `arc_clearance_radii` arc radii, or `recovering` from a stall (which also lifts the limit to floor / r),
/// keeps the curvature and speeds up until the faster wheel is at the floor: in place, that is floor / r.
LimitedTurn limit_turn(const Twist& cmd, const TurnLimit& limit, double target_distance_m, bool recovering);

}  // namespace jetswarm::control

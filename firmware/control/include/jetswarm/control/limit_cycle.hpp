// Limit-cycle obstacle avoidance (paper eqs 12-24, with the fixes of DESIGN 3.2).
#pragma once

#include <optional>
#include <span>
#include <vector>

#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

/// An obstacle's body: a circle on the floor.
struct Circle {
  Vec2 center = Vec2::Zero();
  double radius_m = 0.0;
};

struct LimitCycleParams {
  double robot_radius_m = 0.1;         // the paper's r_robot: the avoidance radius, not necessarily the body
  double delta_m = 0.1;                // the paper's delta: clearance kept beyond robot + obstacle
  double k_mu = 2.0;                   // mu = k_mu / r_v^2 (the paper's mu = 1 orbits too wide in metres)
  double entry_margin_m = 0.05;        // covers v / w_max + v * latency so the turn starts in time
  double lookahead_m = 2.0;            // obstacles farther than this along the path are ignored
  double min_goal_clearance_m = 0.02;  // a goal inside an orbit shrinks r_v to leave it this far outside
  // Hysteresis: the obstacle just left is entered again only when the straight path to the goal
  // cuts its orbit r_v by more than this (first entry: within r_v + entry_margin_m), so pose noise at
  // the exit cannot make the leader chatter in and out.
  double reentry_margin_m = 0.05;
  // The formation's extent beyond the leader on each side (set from the formation's shape), added to
  // r_v on the side that faces the obstacle so that the formation goes around as a whole.
  bool use_formation_footprint = true;
  double footprint_left_m = 0.0;
  double footprint_right_m = 0.0;
  // ... and behind it: a path leader back from a detour rejoins its path only once this much more of the path
  // is past the obstacle, so that turning back to it does not swing the formation's rear through the obstacle.
  double footprint_behind_m = 0.0;
};

/// Obstacles the formation cannot pass between become their enclosing circle (DESIGN 3.2: without
/// merging, nearest-first switching chatters and collides): two clusters merge when an obstacle of one
/// is nearer than min_gap_m to the other's circle (for two single obstacles: their free gap is below
/// min_gap_m), repeated until none is. Merged circles that overlap only each other stay apart.
std::vector<Circle> merge_obstacles(std::span<const Circle> obstacles, double min_gap_m);

/// The free gap below which the formation cannot pass between two obstacles: its footprint on both
/// sides of the leader plus r_robot + delta beyond each side (their safety circles, widened by the
/// footprint, overlap).
double merge_gap_m(const LimitCycleParams& p);

/// The limit-cycle field around an orbit of radius r_v centred at the origin:
/// f = (s y + mu x g, -s x + mu y g), g = r_v^2 - x^2 - y^2. s = +1 clockwise.
struct FieldSample {
  double heading_rad;      // theta_r = atan2(f_y, f_x)
  double curvature_per_m;  // w_r / v along the robot's actual heading (analytic, no differentiation)
};
FieldSample limit_cycle_field(const Vec2& p_rel_m, double heading_rad, double orbit_radius_m, double mu, int direction);

struct AvoidanceOutput {
  bool active = false;       // false: drive straight to the target
  double heading_rad = 0.0;  // reference heading (field or straight line)
  double curvature_per_m = 0.0;
  Circle orbit;              // the orbit being followed when active (radius r_v)
  int direction = 0;         // +1 clockwise, -1 counter-clockwise, 0 when inactive
  bool unreachable = false;  // target inside an obstacle, or a dead end after reversing once
};

/// Decides, each control step, whether an obstacle disturbs the straight path to the target and
/// gives the reference heading. Stateful (latched obstacle and direction), but pure: no clock, no I/O.
class LimitCycleAvoider {
 public:
  explicit LimitCycleAvoider(LimitCycleParams params = {}) : params_(params) {}

  AvoidanceOutput update(const Pose2& robot, const Vec2& target, std::span<const Circle> obstacles);
  void reset();
  int reversals() const { return reversals_; }
  const LimitCycleParams& params() const { return params_; }
  void set_params(const LimitCycleParams& p) { params_ = p; }

 private:
  AvoidanceOutput straight(const Pose2& robot, const Vec2& target) const;
  /// r_v for a cluster when circled in `direction` (-1: obstacle on the left, counter-clockwise).
  double orbit_radius(const Circle& cluster, int direction) const;
  AvoidanceOutput follow(const Pose2& robot, const Vec2& target);

  LimitCycleParams params_;
  bool active_ = false;
  Circle cluster_;  // the (merged) obstacle body being avoided
  double orbit_radius_m_ = 0.0;
  int direction_ = 0;
  double last_angle_rad_ = 0.0;
  double swept_rad_ = 0.0;  // signed angle swept around the obstacle since entry
  int reversals_ = 0;
  bool unreachable_ = false;
  std::optional<Circle> left_;  // the obstacle last left (re-entry needs reentry_margin_m)
};

}  // namespace jetswarm::control

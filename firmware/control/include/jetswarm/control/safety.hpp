// The last stage of every robot's command: a minimally invasive safety filter (safety barrier
// certificates on the robot's offset point; Wang, Ames, Egerstedt 2017; DESIGN 3.5), with
// deadlock detection and recovery.
#pragma once

#include <algorithm>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "jetswarm/control/limit_cycle.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::control {

/// An axis-aligned arena the robots must stay inside.
struct Arena {
  Vec2 min_m;
  Vec2 max_m;
};

/// D_s when none is given: two bodies and this clearance.
inline constexpr double kSafetyClearanceM = 0.02;
constexpr double default_safety_distance_m(double body_radius_m) { return 2.0 * body_radius_m + kSafetyClearanceM; }

struct SafetyParams {
  bool enabled = true;
  double body_radius_m = 0.07;  // kept from obstacle bodies, the arena's walls and (2x) other robots
  // D_s: smallest allowed distance between two axle centres; at least 2 body_radius_m (checked by
  // check_safety_params; the filter never uses less than 2 body_radius_m whatever it is given).
  double safety_distance_m = default_safety_distance_m(0.07);
  double obstacle_margin_m = 0.02;  // extra clearance from obstacle bodies
  // gamma in dh/dt >= -gamma h (1/s). A linear class-K function: DESIGN 3.5 suggests h^3, which at
  // these distances (h ~ 1e-3 m^2) lets robots approach so slowly that they hover far outside D_s.
  double barrier_gain = 4.0;
  double range_m = 1.0;  // neighbours and obstacles farther than this are ignored
  // The barrier acts on the point projection_d_m ahead of each axle centre (the unicycle's velocity
  // there is any 2-D vector). Small keeps tight formations feasible (the point separation must be
  // D_s + 2 d); large turns less sharply.
  double projection_d_m = 0.01;
  std::optional<Arena> arena;
  // Deadlock: the filter holds the robot (|u| < stall_ratio |u_nominal|), or stops it for want of any
  // safe command (infeasible), while the nominal command asks to move, for longer than stall_time_s:
  // steer the nominal command sideways for recover_time_s; if still infeasible, under relaxed
  // barriers (none may get worse, none must be restored now).
  double stall_ratio = 0.2;
  double stall_min_speed_mps = 0.01;
  double stall_time_s = 2.0;
  double recover_time_s = 2.0;
};

/// D_s + 2 d as the filter applies it: the smallest distance kept between two robots' offset points
/// (never below two bodies, whatever safety_distance_m says).
inline double offset_point_separation_m(const SafetyParams& p) {
  return std::max(p.safety_distance_m, 2.0 * p.body_radius_m) + 2.0 * p.projection_d_m;
}

/// Another robot whose offset point is farther than this from ours is ignored by the filter
/// (range_m + D_s + 2 d): what the caller may cull before predicting it.
inline double robot_cutoff_m(const SafetyParams& p) { return p.range_m + offset_point_separation_m(p); }

/// Whether the parameters are consistent; the one check today is safety_distance_m's (the error says
/// what it must be, for the caller to name the key).
Result<> check_safety_params(const SafetyParams& p);

/// One constraint a . u <= b on the offset point's velocity u.
struct HalfPlane {
  Vec2 a;
  double b;
};

class SafetyFilter {
 public:
  explicit SafetyFilter(SafetyParams params = {}) : params_(params) {}

  struct Output {
    Twist twist;
    bool modified = false;      // the nominal command was changed
    bool infeasible = false;    // no safe command: stopped
    bool recovering = false;    // deadlock recovery under way
    int deadlocks = 0;          // recoveries started so far (both kinds)
    int infeasible_stalls = 0;  // of those, started from a stop with no safe command (infeasible)
  };

  /// `others` are the other robots' axle-centre poses (predicted to now).
  Output filter(const Pose2& self, const Twist& nominal, std::span<const Pose2> others,
                std::span<const Circle> obstacles, double time_s);
  /// The same, given the others' offset points (`Pose2::offset_point(params().projection_d_m)`), as a caller
  /// that predicts them computes them (integrated_offset_point).
  Output filter_offset_points(const Pose2& self, const Twist& nominal, std::span<const Vec2> other_points,
                              std::span<const Circle> obstacles, double time_s);

  const SafetyParams& params() const { return params_; }

 private:
  SafetyParams params_;
  std::optional<double> stalled_since_s_;
  std::optional<double> recover_until_s_;
  int deadlocks_ = 0;
  int infeasible_stalls_ = 0;
  std::vector<HalfPlane> constraints_;  // scratch (capacity kept between steps)
  std::vector<Vec2> other_points_;      // scratch: filter()'s offset points of the others
};

/// Minimises |u - u_nominal| subject to a_k . u <= b_k (2-D, few constraints): the nominal point,
/// the projections on each line and the pairwise vertices, the nearest feasible one. nullopt if none.
std::optional<Vec2> project_onto_half_planes(const Vec2& nominal, std::span<const HalfPlane> constraints);

}  // namespace jetswarm::control

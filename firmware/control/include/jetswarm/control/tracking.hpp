// Leader path tracking (Kanayama et al.; paper eqs 7-11) and the reference generators it tracks.
#pragma once

#include <vector>

#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

/// Paper's Kx, Ky, Ktheta. Stable for all > 0 and v_r > 0; critical damping at k3 = 2 sqrt(k2).
struct TrackingGains {
  double k1_per_s = 2.0;
  double k2_per_m2 = 100.0;
  double k3_per_m = 20.0;
};

/// The reference a tracker follows at one instant: pose and feed-forward twist.
struct Reference {
  Pose2 pose;
  Twist twist;
};

/// Tracking error in the robot frame: e = R(theta)^T (q_r - q), e3 wrapped (paper eq 8).
struct TrackingError {
  double along_m = 0.0;      // e1
  double lateral_m = 0.0;    // e2
  double heading_rad = 0.0;  // e3
};
TrackingError tracking_error(const Pose2& robot, const Pose2& reference);

/// v = v_r cos e3 + k1 e1;  w = w_r + k3 |v_r| sin e3 + k2 v_r e2 (paper eq 11; |v_r| when reversing).
Twist kanayama(const TrackingError& e, const Twist& reference, const TrackingGains& gains);

/// A straight line from `start` at `heading_rad`, travelled at speed_mps (the paper's simulation a).
struct LineReference {
  Vec2 start;
  double heading_rad = 0.0;
  double speed_mps = 0.0;
  Reference at(double t_s) const;
};

/// A polyline of waypoints travelled at constant speed; the reference stops at the last one.
/// corner_radius_m > 0 rounds each corner with a circular arc of that radius, tangent to both legs
/// (smaller where a leg is too short for it: an arc takes at most half of an inner leg, all of an end
/// leg); on the arc the reference's curvature is 1/R, so its feed-forward is w = +-v / R.
/// 0 keeps the sharp corners (the paper's).
class PolylineReference {
 public:
  PolylineReference(std::vector<Vec2> waypoints, double speed_mps, double corner_radius_m = 0.0);
  Reference at(double t_s) const;
  double duration_s() const { return total_length_m_ / speed_mps_; }
  double length_m() const { return total_length_m_; }
  double speed_mps() const { return speed_mps_; }
  double corner_radius_m() const { return corner_radius_m_; }
  const std::vector<Vec2>& waypoints() const { return waypoints_; }

  /// A straight leg (curvature 0) or an arc (curvature +-1/R, + turning left), from `start` at `heading_rad`.
  struct Piece {
    Vec2 start;
    double heading_rad = 0.0;
    double curvature_per_m = 0.0;
    double length_m = 0.0;
  };
  const std::vector<Piece>& pieces() const { return pieces_; }

 private:
  std::vector<Vec2> waypoints_;
  double speed_mps_;
  double corner_radius_m_ = 0.0;
  std::vector<Piece> pieces_;
  std::vector<double> cumulative_m_;  // path length at the start of each piece
  double total_length_m_ = 0.0;
};

/// The corner radius a formation can follow: its widest side (the outermost follower's lateral offset
/// plus its body, as formation_footprint gives it), so the inner robots turn about a point no farther
/// inside than themselves and none has to reverse.
double formation_corner_radius_m(double footprint_left_m, double footprint_right_m);

/// Go-to-goal with orientation free (polar law, Siegwart's rho/alpha with k_alpha > k_rho):
/// drives toward a heading reference at a speed tapered by distance and by cos(heading error),
/// and stops inside the tolerance instead of circling the goal.
struct GoalGains {
  double k_rho_per_s = 0.5;    // speed taper near the goal: v_r = min(v_nominal, k_rho * rho)
  double k_alpha_per_s = 2.0;  // heading gain; > k_rho for the polar law's stability
  double tolerance_m = 0.02;   // stop inside this distance
  // Goal latch hysteresis: once stopped, drive again only after being farther than
  // tolerance_m + release_margin_m for release_after_s on end (an outlier or noise never releases it).
  double release_margin_m = 0.08;
  double release_after_s = 1.0;
  double rotate_in_place_rad = 1.4;  // beyond this heading error, turn without driving
  // Inside this distance the heading gain tapers linearly to zero: the bearing to a goal a few pose-noise
  // widths away is noise, and steering on it swung the leader (and a wide formation's outer robots).
  double steer_taper_m = 0.1;
};

struct GoalCommand {
  Twist twist;
  bool reached = false;
};

/// `heading_ref_rad` and `curvature_ref_per_m` come from the direction field (straight line to the goal,
/// or the limit cycle around an obstacle); distance_m is the distance left to the goal.
GoalCommand go_to_goal(const Pose2& robot, double heading_ref_rad, double curvature_ref_per_m, double distance_m,
                       double nominal_speed_mps, const GoalGains& gains);

}  // namespace jetswarm::control

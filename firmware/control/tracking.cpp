#include "jetswarm/control/tracking.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::control {

TrackingError tracking_error(const Pose2& robot, const Pose2& reference) {
  const double dx = reference.x_m - robot.x_m;
  const double dy = reference.y_m - robot.y_m;
  const double c = std::cos(robot.heading_rad);
  const double s = std::sin(robot.heading_rad);
  return {c * dx + s * dy, -s * dx + c * dy, wrap_angle(reference.heading_rad - robot.heading_rad)};
}

Twist kanayama(const TrackingError& e, const Twist& ref, const TrackingGains& g) {
  return {
      ref.v_mps * std::cos(e.heading_rad) + g.k1_per_s * e.along_m,
      ref.w_radps + g.k3_per_m * std::abs(ref.v_mps) * std::sin(e.heading_rad) + g.k2_per_m2 * ref.v_mps * e.lateral_m};
}

Reference LineReference::at(double t_s) const {
  const Vec2 p = start + speed_mps * t_s * unit(heading_rad);
  return {{p.x(), p.y(), heading_rad}, {speed_mps, 0.0}};
}

PolylineReference::PolylineReference(std::vector<Vec2> waypoints, double speed_mps)
    : waypoints_(std::move(waypoints)), speed_mps_(speed_mps) {
  cumulative_m_.push_back(0.0);
  for (std::size_t i = 1; i < waypoints_.size(); ++i)
    cumulative_m_.push_back(cumulative_m_.back() + (waypoints_[i] - waypoints_[i - 1]).norm());
  total_length_m_ = cumulative_m_.back();
}

Reference PolylineReference::at(double t_s) const {
  if (waypoints_.size() < 2) {
    const Vec2 p = waypoints_.empty() ? Vec2::Zero() : waypoints_.front();
    return {{p.x(), p.y(), 0.0}, {}};
  }
  const double s = std::clamp(speed_mps_ * t_s, 0.0, total_length_m_);
  std::size_t i = 1;
  while (i + 1 < waypoints_.size() && cumulative_m_[i] < s) ++i;
  const Vec2 a = waypoints_[i - 1];
  const Vec2 b = waypoints_[i];
  const double seg = cumulative_m_[i] - cumulative_m_[i - 1];
  const double frac = seg > 0.0 ? (s - cumulative_m_[i - 1]) / seg : 1.0;
  const Vec2 p = a + frac * (b - a);
  const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
  const bool finished = s >= total_length_m_;
  return {{p.x(), p.y(), heading}, {finished ? 0.0 : speed_mps_, 0.0}};
}

GoalCommand go_to_goal(const Pose2& robot, double heading_ref_rad, double curvature_ref_per_m, double distance_m,
                       double nominal_speed_mps, const GoalGains& g) {
  if (distance_m <= g.tolerance_m) return {{}, true};
  const double alpha = wrap_angle(heading_ref_rad - robot.heading_rad);
  const double v_ref = std::min(nominal_speed_mps, g.k_rho_per_s * distance_m);
  // Slow down with cos(heading error) (DESIGN 3.2); turn in place when the error is large.
  const double v = std::abs(alpha) > g.rotate_in_place_rad ? 0.0 : v_ref * std::max(0.0, std::cos(alpha));
  const double taper = g.steer_taper_m > 0.0 ? std::min(1.0, distance_m / g.steer_taper_m) : 1.0;
  return {{v, curvature_ref_per_m * v + taper * g.k_alpha_per_s * alpha}, false};
}

}  // namespace jetswarm::control

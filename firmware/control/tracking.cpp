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

namespace {
// The pose a distance `s` into a piece.
Pose2 along(const PolylineReference::Piece& piece, double s) {
  const double k = piece.curvature_per_m;
  if (std::abs(k) < 1e-12) {
    const Vec2 p = piece.start + s * unit(piece.heading_rad);
    return {p.x(), p.y(), piece.heading_rad};
  }
  const double heading = piece.heading_rad + k * s;
  // Integral of (cos, sin)(heading0 + k u) du from 0 to s.
  const Vec2 p =
      piece.start +
      Vec2(std::sin(heading) - std::sin(piece.heading_rad), std::cos(piece.heading_rad) - std::cos(heading)) / k;
  return {p.x(), p.y(), wrap_angle(heading)};
}
}  // namespace

PolylineReference::PolylineReference(std::vector<Vec2> waypoints, double speed_mps, double corner_radius_m)
    : waypoints_(std::move(waypoints)), speed_mps_(speed_mps), corner_radius_m_(std::max(0.0, corner_radius_m)) {
  // Repeated waypoints make no leg.
  std::vector<Vec2> pts;
  for (const auto& w : waypoints_)
    if (pts.empty() || (w - pts.back()).norm() > 1e-9) pts.push_back(w);
  const std::size_t legs = pts.size() < 2 ? 0 : pts.size() - 1;
  // Tangent length of the arc at each inner waypoint (0: a sharp corner).
  std::vector<double> tangent(pts.size(), 0.0);
  std::vector<double> turn(pts.size(), 0.0);
  for (std::size_t i = 1; i + 1 < pts.size(); ++i) {
    const Vec2 in = pts[i] - pts[i - 1];
    const Vec2 out = pts[i + 1] - pts[i];
    turn[i] = wrap_angle(std::atan2(out.y(), out.x()) - std::atan2(in.y(), in.x()));
    const double half = 0.5 * std::abs(turn[i]);
    if (corner_radius_m_ <= 0.0 || half < 1e-9 || half > 0.5 * kPi - 1e-6) continue;  // straight, or a U-turn
    // An arc takes at most half of an inner leg and all of an end leg.
    const double room_in = i == 1 ? in.norm() : 0.5 * in.norm();
    const double room_out = i + 2 == pts.size() ? out.norm() : 0.5 * out.norm();
    tangent[i] = std::min({corner_radius_m_ * std::tan(half), room_in, room_out});
  }
  for (std::size_t l = 0; l < legs; ++l) {
    const Vec2 a = pts[l];
    const Vec2 b = pts[l + 1];
    const Vec2 dir = (b - a).normalized();
    const double heading = std::atan2(dir.y(), dir.x());
    const double from = tangent[l];
    const double to = (b - a).norm() - tangent[l + 1];
    if (to - from > 1e-12) pieces_.push_back({a + from * dir, heading, 0.0, to - from});
    if (tangent[l + 1] > 0.0) {
      const double half = 0.5 * std::abs(turn[l + 1]);
      const double radius = tangent[l + 1] / std::tan(half);
      const double sign = turn[l + 1] > 0.0 ? 1.0 : -1.0;
      pieces_.push_back({b - tangent[l + 1] * dir, heading, sign / radius, radius * std::abs(turn[l + 1])});
    }
  }
  cumulative_m_.reserve(pieces_.size());
  for (const auto& piece : pieces_) {
    cumulative_m_.push_back(total_length_m_);
    total_length_m_ += piece.length_m;
  }
}

Reference PolylineReference::at(double t_s) const {
  if (pieces_.empty()) {
    const Vec2 p = waypoints_.empty() ? Vec2::Zero() : waypoints_.front();
    return {{p.x(), p.y(), 0.0}, {}};
  }
  const double s = std::clamp(speed_mps_ * t_s, 0.0, total_length_m_);
  std::size_t i = 0;
  while (i + 1 < pieces_.size() && cumulative_m_[i + 1] <= s) ++i;
  const Piece& piece = pieces_[i];
  const bool finished = s >= total_length_m_;
  const double v = finished ? 0.0 : speed_mps_;
  return {along(piece, std::min(s - cumulative_m_[i], piece.length_m)), {v, v * piece.curvature_per_m}};
}

double formation_corner_radius_m(double footprint_left_m, double footprint_right_m) {
  return std::max({0.0, footprint_left_m, footprint_right_m});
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

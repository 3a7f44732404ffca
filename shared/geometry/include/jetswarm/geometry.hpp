// Planar geometry shared by every part: angles, poses in SE(2), unit vectors.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace jetswarm {

using Vec2 = Eigen::Vector2d;

inline constexpr double kPi = std::numbers::pi;

/// Maps an angle to (-pi, pi].
inline double wrap_angle(double angle_rad) {
  // Already in range (the common case): remainder() would return it unchanged, bit for bit, and it is
  // slow (a rounding-mode switch in glibc; 16 % of `swarm-sim run` at 100 robots, docs/PERFORMANCE.md).
  if (angle_rad > -kPi && angle_rad <= kPi) return angle_rad;
  double a = std::remainder(angle_rad, 2.0 * kPi);  // [-pi, pi]
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

/// e(a) = (cos a, sin a).
inline Vec2 unit(double angle_rad) { return {std::cos(angle_rad), std::sin(angle_rad)}; }

/// z component of the planar cross product a x b.
inline double cross(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// A robot's pose in the world (floor) frame: axle centre and heading.
struct Pose2 {
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;

  Vec2 position() const { return {x_m, y_m}; }
  /// The point d metres ahead of the axle centre on the heading.
  Vec2 offset_point(double d_m) const { return position() + d_m * unit(heading_rad); }
};

/// Linear and angular velocity of a unicycle.
struct Twist {
  double v_mps = 0.0;
  double w_radps = 0.0;
};

/// Exact unicycle integration for a constant twist over dt (arc, not Euler).
inline Pose2 integrate_unicycle(const Pose2& p, const Twist& u, double dt_s) {
  const double dth = u.w_radps * dt_s;
  Pose2 out = p;
  if (std::abs(dth) < 1e-9) {
    const double mid = p.heading_rad + 0.5 * dth;
    out.x_m += u.v_mps * dt_s * std::cos(mid);
    out.y_m += u.v_mps * dt_s * std::sin(mid);
  } else {
    const double radius = u.v_mps / u.w_radps;
    out.x_m += radius * (std::sin(p.heading_rad + dth) - std::sin(p.heading_rad));
    out.y_m -= radius * (std::cos(p.heading_rad + dth) - std::cos(p.heading_rad));
  }
  out.heading_rad = wrap_angle(p.heading_rad + dth);
  return out;
}

/// integrate_unicycle(p, u, dt_s).offset_point(d_m), bit for bit, with one sincos fewer on an arc: the end
/// heading's cosine and sine are the arc's when no wrap moved it (the safety filter's prediction of every
/// robot near; `sincos` was a tenth of `swarm-sim run` at 100 robots, docs/PERFORMANCE.md).
inline Vec2 integrated_offset_point(const Pose2& p, const Twist& u, double dt_s, double d_m) {
  const double dth = u.w_radps * dt_s;
  const double end = p.heading_rad + dth;
  if (std::abs(dth) < 1e-9 || wrap_angle(end) != end) return integrate_unicycle(p, u, dt_s).offset_point(d_m);
  const double c = std::cos(end);
  const double s = std::sin(end);
  const double radius = u.v_mps / u.w_radps;
  const Vec2 position(p.x_m + radius * (s - std::sin(p.heading_rad)), p.y_m - radius * (c - std::cos(p.heading_rad)));
  return position + d_m * Vec2(c, s);
}

/// Distance from point p to the segment a-b, and the segment parameter t in [0, 1] of the closest point.
struct SegmentDistance {
  double distance_m;
  double t;
};
inline SegmentDistance distance_to_segment(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return {(a + t * ab - p).norm(), t};
}

}  // namespace jetswarm

#include "jetswarm/control/safety.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

namespace jetswarm::control {

namespace {

constexpr double kSlack = 1e-9;

bool feasible(const Vec2& u, std::span<const HalfPlane> cs) {
  for (const auto& c : cs)
    if (c.a.dot(u) > c.b + kSlack * (1.0 + std::abs(c.b))) return false;
  return true;
}

}  // namespace

Result<> check_safety_params(const SafetyParams& p) {
  if (!(p.safety_distance_m >= 2.0 * p.body_radius_m)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "must be at least 2 x body_radius_m = %.3g m (bodies of %.3g m overlap "
                  "otherwise), got %.3g m",
                  2.0 * p.body_radius_m, p.body_radius_m, p.safety_distance_m);
    return Result<>::failure(buf);
  }
  return {};
}

std::optional<Vec2> project_onto_half_planes(const Vec2& nominal, std::span<const HalfPlane> cs) {
  if (feasible(nominal, cs)) return nominal;
  std::optional<Vec2> best;
  double best_d2 = std::numeric_limits<double>::infinity();
  auto consider = [&](const Vec2& u) {
    const double d2 = (u - nominal).squaredNorm();
    if (d2 < best_d2 && feasible(u, cs)) {
      best = u;
      best_d2 = d2;
    }
  };
  for (const auto& c : cs) {
    const double n2 = c.a.squaredNorm();
    if (n2 < 1e-18) continue;
    const double excess = c.a.dot(nominal) - c.b;
    if (excess > 0.0) consider(nominal - (excess / n2) * c.a);
  }
  for (std::size_t i = 0; i < cs.size(); ++i) {
    for (std::size_t j = i + 1; j < cs.size(); ++j) {
      const double det = cross(cs[i].a, cs[j].a);
      if (std::abs(det) < 1e-12) continue;
      // Solve [a_i; a_j] u = [b_i; b_j].
      const Vec2 u((cs[i].b * cs[j].a.y() - cs[j].b * cs[i].a.y()) / det,
                   (cs[i].a.x() * cs[j].b - cs[j].a.x() * cs[i].b) / det);
      consider(u);
    }
  }
  return best;
}

SafetyFilter::Output SafetyFilter::filter(const Pose2& self, const Twist& nominal, std::span<const Pose2> others,
                                          std::span<const Circle> obstacles, double time_s) {
  other_points_.clear();
  for (const auto& o : others) other_points_.push_back(o.offset_point(params_.projection_d_m));
  return filter_offset_points(self, nominal, other_points_, obstacles, time_s);
}

SafetyFilter::Output SafetyFilter::filter_offset_points(const Pose2& self, const Twist& nominal,
                                                        std::span<const Vec2> other_points,
                                                        std::span<const Circle> obstacles, double time_s) {
  const SafetyParams& p = params_;
  const double d_m = p.projection_d_m;
  Output out;
  out.twist = nominal;
  out.deadlocks = deadlocks_;
  out.infeasible_stalls = infeasible_stalls_;
  if (!p.enabled) return out;

  // Offset point P = p + d e(theta) and its velocity u = T(theta) (v, w): invertible for d > 0.
  const double c = std::cos(self.heading_rad);
  const double s = std::sin(self.heading_rad);
  const Vec2 pt = self.position() + d_m * Vec2(c, s);  // offset_point(d_m), its sincos once
  Vec2 u_nom(c * nominal.v_mps - d_m * s * nominal.w_radps, s * nominal.v_mps + d_m * c * nominal.w_radps);

  const bool recovering = recover_until_s_ && time_s < *recover_until_s_;
  if (recovering) {
    // Deadlock recovery: turn the nominal request 60 degrees to the right (every robot the same way,
    // so two robots facing each other pass on their right).
    u_nom = Eigen::Rotation2Dd(-kPi / 3.0) * u_nom;
  } else {
    recover_until_s_.reset();
  }

  std::vector<HalfPlane>& cs = constraints_;
  cs.clear();
  // Robots: |P_i - P_j| >= D_s + 2d keeps the axle centres D_s apart; each robot takes half (DESIGN 3.5).
  // Never below two bodies, whatever the configuration says (check_safety_params refuses such a value).
  const double ds = offset_point_separation_m(p);
  const double cutoff = robot_cutoff_m(p);
  for (const Vec2& q : other_points) {
    const Vec2 diff = pt - q;
    if (diff.squaredNorm() > cutoff * cutoff) continue;
    const double h = diff.squaredNorm() - ds * ds;
    cs.push_back({-2.0 * diff, 0.5 * p.barrier_gain * h});
  }
  // Obstacles: |P - c| >= R + body + d + margin keeps the body out; the robot takes it all.
  for (const auto& ob : obstacles) {
    const Vec2 diff = pt - ob.center;
    const double r = ob.radius_m + p.body_radius_m + d_m + p.obstacle_margin_m;
    if (diff.norm() > p.range_m + r) continue;
    const double h = diff.squaredNorm() - r * r;
    cs.push_back({-2.0 * diff, p.barrier_gain * h});
  }
  // Arena walls: linear barriers on P's distance to each wall.
  if (p.arena) {
    const double inset = p.body_radius_m + d_m;
    const double k = 2.0;  // 1/s: the approach speed allowed per metre from the wall
    cs.push_back({{-1.0, 0.0}, k * (pt.x() - p.arena->min_m.x() - inset)});
    cs.push_back({{1.0, 0.0}, k * (p.arena->max_m.x() - inset - pt.x())});
    cs.push_back({{0.0, -1.0}, k * (pt.y() - p.arena->min_m.y() - inset)});
    cs.push_back({{0.0, 1.0}, k * (p.arena->max_m.y() - inset - pt.y())});
  }

  std::optional<Vec2> u = project_onto_half_planes(u_nom, cs);
  const bool infeasible = !u;
  if (infeasible && recovering) {
    // Recovering from an infeasible stall (robots at one pose, or squeezed): the barriers already
    // violated cannot all be restored at once. Relaxed, each only forbids getting worse
    // (b >= 0), so u = 0 is feasible and the robot moves under the rest.
    for (auto& hp : cs) hp.b = std::max(hp.b, 0.0);
    u = project_onto_half_planes(u_nom, cs);
  }
  const Vec2 u_applied = u.value_or(Vec2::Zero());
  if (!u) {
    out.twist = {};
    out.infeasible = true;  // no safe command: stopped (and counted as a stall below)
    out.modified = true;
  } else if (!recovering && (*u - u_nom).squaredNorm() < 1e-18) {
    stalled_since_s_.reset();
    return out;  // already safe: untouched
  } else {
    out.modified = true;
    out.recovering = recovering;
    out.twist = {c * u->x() + s * u->y(), (-s * u->x() + c * u->y()) / d_m};
  }

  // Deadlock: held back (or stopped: no safe command) by the filter while asked to move.
  const double nominal_speed = u_nom.norm();
  const bool stalled =
      !recovering && nominal_speed > p.stall_min_speed_mps && u_applied.norm() < p.stall_ratio * nominal_speed;
  if (!stalled) {
    stalled_since_s_.reset();
  } else if (!stalled_since_s_) {
    stalled_since_s_ = time_s;
  } else if (time_s - *stalled_since_s_ > p.stall_time_s) {
    stalled_since_s_.reset();
    recover_until_s_ = time_s + p.recover_time_s;
    ++deadlocks_;
    if (infeasible) ++infeasible_stalls_;
  }
  out.infeasible_stalls = infeasible_stalls_;
  out.deadlocks = deadlocks_;
  return out;
}

}  // namespace jetswarm::control

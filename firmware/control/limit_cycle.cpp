#include "jetswarm/control/limit_cycle.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace jetswarm::control {

namespace {
// The enclosing circle of two circles (DESIGN 3.2); one inside the other keeps the larger.
Circle enclosing(const Circle& a, const Circle& b) {
  const double dist = (b.center - a.center).norm();
  if (dist + std::min(a.radius_m, b.radius_m) <= std::max(a.radius_m, b.radius_m))
    return a.radius_m >= b.radius_m ? a : b;
  Circle c;
  c.radius_m = 0.5 * (dist + a.radius_m + b.radius_m);
  c.center = a.center + (c.radius_m - a.radius_m) * (b.center - a.center) / dist;
  return c;
}

double gap(const Circle& a, const Circle& b) { return (b.center - a.center).norm() - a.radius_m - b.radius_m; }

struct Cluster {
  Circle circle;                // what the leader orbits
  std::vector<Circle> members;  // the obstacles themselves
};

// True when an obstacle of `b` is nearer than min_gap_m to the circle of `a`: the leader on a's orbit
// would take the formation into it. For single obstacles this is their own free gap.
bool blocks(const Cluster& a, const Cluster& b, double min_gap_m) {
  return std::any_of(b.members.begin(), b.members.end(), [&](const Circle& m) { return gap(a.circle, m) < min_gap_m; });
}
}  // namespace

std::vector<Circle> merge_obstacles(std::span<const Circle> obstacles, double min_gap_m) {
  std::vector<Cluster> clusters;
  for (const auto& o : obstacles) clusters.push_back({o, {o}});
  // Merge two clusters when an obstacle of one is within min_gap_m of the other's circle, until none is.
  // Only real obstacles count: two merged circles that overlap each other but no obstacle stay apart.
  bool merged = true;
  while (merged) {
    merged = false;
    for (std::size_t i = 0; i < clusters.size() && !merged; ++i) {
      for (std::size_t j = i + 1; j < clusters.size() && !merged; ++j) {
        if (!blocks(clusters[i], clusters[j], min_gap_m) && !blocks(clusters[j], clusters[i], min_gap_m)) continue;
        clusters[i].circle = enclosing(clusters[i].circle, clusters[j].circle);
        clusters[i].members.insert(clusters[i].members.end(), clusters[j].members.begin(), clusters[j].members.end());
        clusters.erase(clusters.begin() + static_cast<std::ptrdiff_t>(j));
        merged = true;
      }
    }
  }
  std::vector<Circle> out;
  out.reserve(clusters.size());
  for (const auto& c : clusters) out.push_back(c.circle);
  return out;
}

FieldSample limit_cycle_field(const Vec2& p, double heading_rad, double rv, double mu, int direction) {
  const double s = static_cast<double>(direction);
  const double x = p.x();
  const double y = p.y();
  const double g = rv * rv - x * x - y * y;
  const double fx = s * y + mu * x * g;
  const double fy = -s * x + mu * y * g;
  const double n2 = fx * fx + fy * fy;
  if (n2 < 1e-18) return {heading_rad, 0.0};  // at the centre the field vanishes: keep the heading
  // f_dot = J (cos th, sin th) v; w_r / v = (fx * fdot_y - fy * fdot_x) / |f|^2 (DESIGN 3.2)
  const double c = std::cos(heading_rad);
  const double sn = std::sin(heading_rad);
  const double jxx = mu * (g - 2.0 * x * x);
  const double jxy = s - 2.0 * mu * x * y;
  const double jyx = -s - 2.0 * mu * x * y;
  const double jyy = mu * (g - 2.0 * y * y);
  const double dfx = jxx * c + jxy * sn;
  const double dfy = jyx * c + jyy * sn;
  return {std::atan2(fy, fx), (fx * dfy - fy * dfx) / n2};
}

void LimitCycleAvoider::reset() {
  active_ = false;
  direction_ = 0;
  swept_rad_ = 0.0;
  reversals_ = 0;
  unreachable_ = false;
  left_.reset();
}

AvoidanceOutput LimitCycleAvoider::straight(const Pose2& robot, const Vec2& target) const {
  AvoidanceOutput out;
  const Vec2 to_target = target - robot.position();
  out.heading_rad = to_target.squaredNorm() > 0.0 ? std::atan2(to_target.y(), to_target.x()) : robot.heading_rad;
  out.unreachable = unreachable_;
  return out;
}

double LimitCycleAvoider::orbit_radius(const Circle& cluster, int direction) const {
  const double footprint = direction < 0 ? params_.footprint_left_m : params_.footprint_right_m;
  return params_.robot_radius_m + cluster.radius_m + params_.delta_m + footprint;
}

double merge_gap_m(const LimitCycleParams& p) {
  // The formation passes between two obstacles with r_robot + delta to spare on each side of its footprint.
  return 2.0 * (p.robot_radius_m + p.delta_m) + p.footprint_left_m + p.footprint_right_m;
}

AvoidanceOutput LimitCycleAvoider::update(const Pose2& robot, const Vec2& target, std::span<const Circle> obstacles) {
  const LimitCycleParams& p = params_;
  const std::vector<Circle> clusters = merge_obstacles(obstacles, merge_gap_m(p));
  const Vec2 r = robot.position();

  if (active_) {
    // Keep the latched cluster: re-identify it as the merged circle nearest to where it was.
    double best = std::numeric_limits<double>::infinity();
    const Circle* found = nullptr;
    for (const auto& c : clusters) {
      const double dd = (c.center - cluster_.center).norm();
      if (dd < best && dd < cluster_.radius_m + 0.5) {
        best = dd;
        found = &c;
      }
    }
    if (found == nullptr) {
      active_ = false;  // the obstacle is gone
    } else {
      cluster_ = *found;
      return follow(robot, target);
    }
  }

  // Disturbing test on the segment R->T within the look-ahead: the nearest such obstacle wins.
  double nearest = std::numeric_limits<double>::infinity();
  const Circle* hit = nullptr;
  for (const auto& c : clusters) {
    const double rv = orbit_radius(c, cross(target - r, c.center - r) > 0.0 ? -1 : 1);
    const double centre_dist = (c.center - r).norm();
    const bool inside = centre_dist < rv;
    const auto seg = distance_to_segment(c.center, r, target);
    const bool ahead = (target - r).dot(c.center - r) > 0.0;
    // Hysteresis: the obstacle just left (at the tangent point, or near a goal on the orbit where the
    // exit test is ill-conditioned) is entered again only when the straight path cuts its orbit by
    // more than reentry_margin_m; pose noise moves the path by millimetres.
    const bool just_left = left_ && (c.center - left_->center).norm() < left_->radius_m + 0.5;
    const bool disturbing =
        just_left ? ahead && seg.distance_m < rv - p.reentry_margin_m && centre_dist - rv < p.lookahead_m
                  : (inside && ahead) ||
                        (ahead && seg.distance_m < rv + p.entry_margin_m && centre_dist - rv < p.lookahead_m);
    if (disturbing && centre_dist < nearest) {
      nearest = centre_dist;
      hit = &c;
    }
  }
  if (hit == nullptr) return straight(robot, target);

  active_ = true;
  cluster_ = *hit;
  // Direction: obstacle left of the path (c > 0) -> counter-clockwise (s = -1), else clockwise. Latched.
  direction_ = cross(target - r, cluster_.center - r) > 0.0 ? -1 : 1;
  const Vec2 rel = r - cluster_.center;
  last_angle_rad_ = std::atan2(rel.y(), rel.x());
  swept_rad_ = 0.0;
  return follow(robot, target);
}

AvoidanceOutput LimitCycleAvoider::follow(const Pose2& robot, const Vec2& target) {
  const LimitCycleParams& p = params_;
  const Vec2 r = robot.position();
  const Vec2 rel = r - cluster_.center;

  // A target inside the orbit must not make the robot orbit forever: shrink r_v (DESIGN 3.2).
  double rv = orbit_radius(cluster_, direction_);
  const double target_dist = (target - cluster_.center).norm();
  if (target_dist < rv + p.min_goal_clearance_m) {
    rv = target_dist - p.min_goal_clearance_m;
    if (rv < p.robot_radius_m + cluster_.radius_m) {
      unreachable_ = true;
      active_ = false;
      AvoidanceOutput out = straight(robot, target);
      out.unreachable = true;
      return out;
    }
  }
  orbit_radius_m_ = rv;

  // Exit at the tangent point: once the straight path to the target no longer approaches the obstacle.
  if ((target - r).dot(cluster_.center - r) <= 0.0) {
    active_ = false;
    left_ = cluster_;
    return straight(robot, target);
  }

  // Dead end: a full turn around the obstacle without leaving. Reverse once, then give up.
  const double angle = std::atan2(rel.y(), rel.x());
  swept_rad_ += wrap_angle(angle - last_angle_rad_);
  last_angle_rad_ = angle;
  if (std::abs(swept_rad_) > 2.0 * kPi) {
    if (reversals_ >= 1) {
      unreachable_ = true;
      active_ = false;
      AvoidanceOutput out = straight(robot, target);
      out.unreachable = true;
      return out;
    }
    ++reversals_;
    direction_ = -direction_;
    swept_rad_ = 0.0;
  }

  const double mu = p.k_mu / (rv * rv);
  const FieldSample f = limit_cycle_field(rel, robot.heading_rad, rv, mu, direction_);
  AvoidanceOutput out;
  out.active = true;
  out.heading_rad = f.heading_rad;
  out.curvature_per_m = f.curvature_per_m;
  out.orbit = {cluster_.center, rv};
  out.direction = direction_;
  out.unreachable = unreachable_;
  return out;
}

}  // namespace jetswarm::control

#include "jetswarm/control/right_of_way.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::control {

bool comes_across(const Pose2& leader, const Footprint& fp, const CrossingRobot& r, const YieldParams& p) {
  const double c = std::cos(leader.heading_rad);
  const double s = std::sin(leader.heading_rad);
  const Vec2 w = r.position_m - leader.position();
  const double y = -s * w.x() + c * w.y();
  const double uy = -s * r.velocity_mps.x() + c * r.velocity_mps.y();
  const double speed = r.velocity_mps.norm();
  if (!(speed >= p.min_speed_mps) || std::abs(uy) < std::sin(p.min_crossing_rad) * speed) return false;
  return (y < -fp.right_m - p.margin_m && uy > 0.0) || (y > fp.left_m + p.margin_m && uy < 0.0);
}

YieldLimit yield_limit(const Pose2& leader, const Footprint& fp, double ahead_m, double speed_mps,
                       std::span<const CrossingRobot> priority, const YieldParams& p) {
  YieldLimit out;
  if (!(p.range_m > 0.0)) return out;
  const double c = std::cos(leader.heading_rad);
  const double s = std::sin(leader.heading_rad);
  // In the leader's frame (x along its heading): the band its formation sweeps is y in [lo, hi].
  const auto to_leader = [&](const Vec2& w) { return Vec2(c * w.x() + s * w.y(), -s * w.x() + c * w.y()); };
  const double lo = -fp.right_m - p.margin_m;
  const double hi = fp.left_m + p.margin_m;
  const double front = ahead_m;
  const double tail = -fp.behind_m;
  const double v0 = std::max(speed_mps, 0.0);
  for (const auto& r : priority) {
    const Vec2 rel = to_leader(r.position_m - leader.position());
    if (!(rel.squaredNorm() <= p.range_m * p.range_m)) continue;
    const Vec2 u = to_leader(r.velocity_mps);
    const double speed = u.norm();
    if (!(speed >= p.min_speed_mps)) continue;
    if (std::abs(u.y()) < std::sin(p.min_crossing_rad) * speed) continue;
    // When it is inside the band (it crosses it: u.y != 0 here), within the horizon.
    const double t1 = (lo - rel.y()) / u.y();
    const double t2 = (hi - rel.y()) / u.y();
    const double t_in = std::max(0.0, std::min(t1, t2));
    const double t_out = std::min(p.horizon_s, std::max(t1, t2));
    if (!(t_in < t_out)) continue;
    // Where along the path it crosses, with the margin: the stretch the front must not enter before t_out.
    const double x_in = rel.x() + u.x() * t_in;
    const double x_out = rel.x() + u.x() * t_out;
    const double band_lo = std::min(x_in, x_out) - p.margin_m;
    const double band_hi = std::max(x_in, x_out) + p.margin_m;
    if (band_hi < tail) continue;                     // it crosses behind the formation
    if (tail + v0 * t_in > band_hi) continue;         // the formation will have passed before it comes
    const double gap = band_lo - front;               // how far the front is from the band
    if (gap < -p.margin_m) continue;                  // already in it: drive on and clear it
    const double limit = std::max(gap, 0.0) / t_out;  // front reaches band_lo at t_out at the latest
    if (limit < out.speed_mps) {
      out.speed_mps = limit;
      out.yielding_to = r.id;
    }
  }
  return out;
}

}  // namespace jetswarm::control

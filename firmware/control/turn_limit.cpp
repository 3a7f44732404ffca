#include "jetswarm/control/turn_limit.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::control {

LimitedTurn limit_turn(const Twist& cmd, const TurnLimit& limit, double target_distance_m, bool recovering) {
  LimitedTurn out{cmd};
  const double r = limit.half_separation_m;
  const double floor_radps = limit.wheel_floor_mps / r;  // in place, both wheels at the floor
  const double max_w = recovering ? std::max(limit.max_turn_radps, floor_radps) : limit.max_turn_radps;
  if (std::abs(cmd.w_radps) > max_w) {
    const double k = max_w / std::abs(cmd.w_radps);
    out.twist = {cmd.v_mps * k, cmd.w_radps * k};
    out.limited = true;
  }
  const double w = std::abs(out.twist.w_radps);
  const double faster_wheel = std::abs(out.twist.v_mps) + w * r;
  if (!(out.limited || recovering) || faster_wheel >= limit.wheel_floor_mps || !(faster_wheel > 0.0)) return out;
  const double arc_radius = r + limit.wheel_floor_mps / w;
  if (recovering || !out.limited || target_distance_m < limit.arc_clearance_radii * arc_radius) {
    const double k = limit.wheel_floor_mps / faster_wheel;
    out.twist = {out.twist.v_mps * k, out.twist.w_radps * k};
    out.raised = true;
    return out;
  }
  const double v = w * r + limit.wheel_floor_mps;
  out.twist.v_mps = out.twist.v_mps < 0.0 ? -v : v;
  out.on_arc = true;
  return out;
}

}  // namespace jetswarm::control

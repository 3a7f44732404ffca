#include "jetswarm/control/wheels.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::control {

WheelCommand to_wheels(const Twist& cmd, double half_separation_m, double max_wheel_speed_mps) {
  WheelCommand out;
  if (!std::isfinite(cmd.v_mps) || !std::isfinite(cmd.w_radps)) return out;
  double left = cmd.v_mps - cmd.w_radps * half_separation_m;
  double right = cmd.v_mps + cmd.w_radps * half_separation_m;
  const double peak = std::max(std::abs(left), std::abs(right));
  if (peak > max_wheel_speed_mps && peak > 0.0) {
    const double scale = max_wheel_speed_mps / peak;
    left *= scale;
    right *= scale;
    out.saturated = true;
  }
  out.left_mps = left;
  out.right_mps = right;
  out.applied = from_wheels(left, right, half_separation_m);
  return out;
}

}  // namespace jetswarm::control

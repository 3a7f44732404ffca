// Differential-drive wheel mapping (paper eq 35) with curvature-preserving saturation (DESIGN 3.4).
#pragma once

#include "jetswarm/geometry.hpp"

namespace jetswarm::control {

struct WheelCommand {
  double left_mps = 0.0;
  double right_mps = 0.0;
  Twist applied;  // the (v, w) the wheels will perform after saturation: publish this
  bool saturated = false;
};

/// V_L = v - w r, V_R = v + w r (r = half the wheel separation). When a wheel exceeds
/// max_wheel_speed_mps both are scaled by the same factor, so the curvature w/v is kept.
/// Non-finite input gives a stopped command.
WheelCommand to_wheels(const Twist& cmd, double half_separation_m, double max_wheel_speed_mps);

/// Inverse of the mapping: the body twist performed by two wheel speeds.
inline Twist from_wheels(double left_mps, double right_mps, double half_separation_m) {
  return {0.5 * (left_mps + right_mps), (right_mps - left_mps) / (2.0 * half_separation_m)};
}

}  // namespace jetswarm::control

// Differential-drive wheel mapping (paper eq 35) with curvature-preserving saturation (DESIGN 3.4).
#pragma once

#include <array>
#include <cstddef>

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

/// The drive sends exact zero for a wheel asked less than stop_below_mps (drivers::WheelCalibration, DESIGN 5:
/// below it the motor only whines): such a wheel is set to 0 and `applied` recomputed, so the state publishes
/// what the wheels perform, not a turn that never happens (a formation's followers feed it forward).
WheelCommand drop_below_stop(WheelCommand cmd, double stop_below_mps, double half_separation_m);

/// Inverse of the mapping: the body twist performed by two wheel speeds.
inline Twist from_wheels(double left_mps, double right_mps, double half_separation_m) {
  return {0.5 * (left_mps + right_mps), (right_mps - left_mps) / (2.0 * half_separation_m)};
}

/// The online estimate of a robot's wheel bias (docs/CONTROL.md, "Wheels"): two wheels that differ by
/// a fraction Delta of their gain turn the body by beta = Delta / r radians per metre driven beyond the
/// command (r = half the wheel separation). Offline calibration leaves a few percent; at 0.3 m spacing
/// 10 % (beta = 1.7 rad/m at 0.08 m/s) made a leader publish a yaw rate 0.13 rad/s that its body did not
/// perform, and a follower 4.5 m out fed it forward as 0.6 m/s sideways. The estimate compares the
/// heading the camera saw change over a window with the twists the robot believes it performed.
struct WheelBiasParams {
  double gain_per_s = 0.2;         // the rate the estimate learns (1/s); 0 = off
  double window_s = 1.0;           // heading change compared over this long
  double min_travel_m = 0.01;      // windows shorter than this in distance teach nothing (turning in place)
  double max_bias_fraction = 0.3;  // |Delta| the estimate is clamped to: |beta| <= this / r
  double outlier_rad = 0.2;        // a window whose heading residual exceeds this is an outlier, skipped
};

class WheelBiasEstimator {
 public:
  WheelBiasEstimator(WheelBiasParams params, double half_separation_m);

  /// beta (rad/m): the yaw the wheels add per metre beyond the command.
  double bias_radpm() const { return beta_; }
  /// The command the wheels need to perform `desired`.
  Twist compensate(const Twist& desired) const { return {desired.v_mps, desired.w_radps - beta_ * desired.v_mps}; }
  /// What the wheels perform for `commanded`, by the estimate.
  Twist performed(const Twist& commanded) const {
    return {commanded.v_mps, commanded.w_radps + beta_ * commanded.v_mps};
  }
  /// A camera heading stamped at capture, with the distance and yaw the robot believes it had performed
  /// by then (integrals of the performed twist since any fixed origin). A capture not newer than the
  /// last one observed is ignored; a non-finite one teaches nothing.
  void observe(double capture_time_s, double heading_rad, double travel_m, double yaw_rad);
  /// Windows that updated the estimate, and those skipped as outliers.
  int updates() const { return updates_; }
  int outliers() const { return outliers_; }

 private:
  struct Sample {
    double time_s;
    double heading_rad;
    double travel_m;
    double yaw_rad;
  };
  WheelBiasParams params_;
  double max_beta_;
  double beta_ = 0.0;
  std::array<Sample, 256> ring_{};
  std::size_t head_ = 0;
  std::size_t len_ = 0;
  int updates_ = 0;
  int outliers_ = 0;
};

}  // namespace jetswarm::control

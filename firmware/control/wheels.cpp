#include "jetswarm/control/wheels.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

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

WheelCommand drop_below_stop(WheelCommand cmd, double stop_below_mps, double half_separation_m) {
  if (std::abs(cmd.left_mps) >= stop_below_mps && std::abs(cmd.right_mps) >= stop_below_mps) return cmd;
  if (std::abs(cmd.left_mps) < stop_below_mps) cmd.left_mps = 0.0;
  if (std::abs(cmd.right_mps) < stop_below_mps) cmd.right_mps = 0.0;
  cmd.applied = from_wheels(cmd.left_mps, cmd.right_mps, half_separation_m);
  return cmd;
}

WheelBiasEstimator::WheelBiasEstimator(WheelBiasParams params, double half_separation_m)
    : params_(params), max_beta_(params.max_bias_fraction / half_separation_m) {}

void WheelBiasEstimator::observe(double capture_time_s, double heading_rad, double travel_m, double yaw_rad) {
  // Never a NaN estimate (it would stop the wheels for good): a non-finite sample is not kept.
  if (!std::isfinite(capture_time_s) || !std::isfinite(heading_rad) || !std::isfinite(travel_m) ||
      !std::isfinite(yaw_rad))
    return;
  if (len_ > 0 && capture_time_s <= ring_[(head_ + ring_.size() - 1) % ring_.size()].time_s) return;  // not new
  // The newest sample at least window_s old (else the oldest kept) anchors the window ending now.
  std::optional<Sample> anchor;
  for (std::size_t k = 0; k < len_; ++k) {
    const Sample& s = ring_[(head_ + ring_.size() - 1 - k) % ring_.size()];
    anchor = s;
    if (capture_time_s - s.time_s >= params_.window_s) break;
  }
  ring_[head_] = {capture_time_s, heading_rad, travel_m, yaw_rad};
  head_ = (head_ + 1) % ring_.size();
  len_ = std::min(len_ + 1, ring_.size());
  if (!anchor || params_.gain_per_s <= 0.0) return;
  const double span_s = capture_time_s - anchor->time_s;
  const double travel = travel_m - anchor->travel_m;
  if (span_s < 0.5 * params_.window_s || std::abs(travel) < params_.min_travel_m) return;
  // The heading the camera saw change less the yaw believed performed: beta's residual times the travel.
  const double residual = wrap_angle((heading_rad - anchor->heading_rad) - (yaw_rad - anchor->yaw_rad));
  if (std::abs(residual) > params_.outlier_rad) {
    ++outliers_;
    return;
  }
  // Overlapping windows, one per frame: each moves the estimate by gain x (time since the last frame).
  const Sample& prev = ring_[(head_ + ring_.size() - 2) % ring_.size()];
  const double frame_s = std::min(capture_time_s - prev.time_s, params_.window_s);
  const double step = std::clamp(params_.gain_per_s * frame_s, 0.0, 1.0);
  beta_ = std::clamp(beta_ + step * residual / travel, -max_beta_, max_beta_);
  ++updates_;
}

}  // namespace jetswarm::control

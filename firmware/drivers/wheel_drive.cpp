#include "jetswarm/drivers/wheel_drive.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::drivers {

Result<> check_calibration(const WheelCalibration& c) {
  if (!(c.gain_mps_per_duty > 0.0) || !std::isfinite(c.gain_mps_per_duty))
    return Result<>::failure("gain_mps_per_duty must be > 0");
  if (!(c.max_duty > 0.0 && c.max_duty <= 1.0)) return Result<>::failure("max_duty must be in (0, 1]");
  if (!(c.dead_band_duty >= 0.0 && c.dead_band_duty < c.max_duty)) {
    return Result<>::failure("dead_band_duty must be >= 0 and below max_duty");
  }
  if (!(c.trim > -0.5 && c.trim < 0.5)) return Result<>::failure("trim must be in (-0.5, 0.5)");
  if (!(c.stop_below_mps >= 0.0) || !std::isfinite(c.stop_below_mps))
    return Result<>::failure("stop_below_mps must be >= 0");
  return {};
}

double duty_for_speed(double speed_mps, const WheelCalibration& c) {
  if (!std::isfinite(speed_mps)) return 0.0;
  const double magnitude_mps = std::abs(speed_mps);
  if (magnitude_mps < c.stop_below_mps || magnitude_mps == 0.0) return 0.0;
  const double duty = std::min(c.dead_band_duty + (1.0 + c.trim) * magnitude_mps / c.gain_mps_per_duty, c.max_duty);
  return std::copysign(duty, speed_mps);
}

double max_speed_mps(const WheelCalibration& c) {
  return c.gain_mps_per_duty * (c.max_duty - c.dead_band_duty) / (1.0 + c.trim);
}

SimBoardWheels sim_board_wheels(double left_mps, double right_mps, double max_mps, const WheelCalibration& left,
                                const WheelCalibration& right) {
  SimBoardWheels w;
  w.left_mps = std::clamp(left_mps, -max_mps, max_mps);
  w.right_mps = std::clamp(right_mps, -max_mps, max_mps);
  w.left_duty = duty_for_speed(w.left_mps, left);
  w.right_duty = duty_for_speed(w.right_mps, right);
  return w;
}

double CalibratedMotorBoard::max_wheel_speed_mps() const {
  return std::min(max_speed_mps(left_), max_speed_mps(right_));
}

}  // namespace jetswarm::drivers

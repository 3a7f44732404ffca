// Wheel speeds in m/s: the per-wheel calibration to duty, and the interface the control loop drives.
#pragma once

#include <string>

#include "jetswarm/drivers/motor_board.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::drivers {

/// One wheel's measured response (docs/HARDWARE.md says how to measure it). Model, for |duty| above the
/// dead band: |speed| = gain (|duty| - dead_band) / (1 + trim).
struct WheelCalibration {
  double gain_mps_per_duty = 0.5;  // wheel speed per unit duty above the dead band (JetBot: 0.4-0.6)
  double dead_band_duty = 0.0;     // largest duty that does not turn the wheel on the ground
  double max_duty = 1.0;           // duty limit (e.g. to protect 6 V motors on a 12 V battery)
  double trim = 0.0;               // fractional correction of this wheel's duty above the dead band (+0.05 = 5 % more)
  /// Requested speeds below this are sent as exact zero: with dead-band compensation any non-zero request
  /// would otherwise jump to the dead-band duty, and below it the motor only whines (DESIGN §5).
  double stop_below_mps = 0.005;
};

/// Whether the calibration is usable; the error says what is wrong ("dead_band_duty must be below max_duty").
Result<> check_calibration(const WheelCalibration& cal);

/// Signed duty for a signed wheel speed: exact 0 below stop_below_mps (and for non-finite input), else
/// dead_band + (1 + trim) |speed| / gain, clamped to max_duty. Pure.
double duty_for_speed(double speed_mps, const WheelCalibration& cal);
/// The speed max_duty gives: gain (max_duty - dead_band) / (1 + trim).
double max_speed_mps(const WheelCalibration& cal);

/// What the `sim` board sends for a wheel-speed request (bus::Wheels): both speeds clamped to
/// +-max_mps, and the duties a real board would get for them, for the simulated floor's motor model.
/// swarm-fw's sim board and swarm-sim run's robots both send this, so both simulators see one robot.
struct SimBoardWheels {
  double left_mps = 0.0;
  double right_mps = 0.0;
  double left_duty = 0.0;
  double right_duty = 0.0;
};
SimBoardWheels sim_board_wheels(double left_mps, double right_mps, double max_mps, const WheelCalibration& left,
                                const WheelCalibration& right);

/// What the control loop commands: the real board (CalibratedMotorBoard) or, in firmware/app, the sim
/// board that publishes the speeds instead.
class WheelDrive {
 public:
  virtual ~WheelDrive() = default;
  /// Signed wheel speeds in m/s (positive: the robot's forward). Beyond max_wheel_speed_mps the duty
  /// saturates: scale both wheels before calling to keep the curvature (DESIGN §3.4).
  virtual Result<> set_wheel_speeds(double left_mps, double right_mps) = 0;
  /// Motors off. Safe to call repeatedly and after an error.
  virtual Result<> stop() = 0;
  /// The slower wheel's top speed.
  virtual double max_wheel_speed_mps() const = 0;
};

/// A MotorBoard behind the per-wheel calibration.
class CalibratedMotorBoard final : public WheelDrive {
 public:
  CalibratedMotorBoard(MotorBoard& board, WheelCalibration left, WheelCalibration right)
      : board_(board), left_(left), right_(right) {}

  Result<> set_wheel_speeds(double left_mps, double right_mps) override {
    return board_.set_wheels(duty_for_speed(left_mps, left_), duty_for_speed(right_mps, right_));
  }
  Result<> stop() override { return board_.stop(); }
  double max_wheel_speed_mps() const override;

  MotorBoard& board() { return board_; }

 private:
  MotorBoard& board_;
  WheelCalibration left_;
  WheelCalibration right_;
};

}  // namespace jetswarm::drivers

// The one place a robot's wheels are chosen: the motor board over I2C, or the `sim` board (no hardware).
#pragma once

#include <memory>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/drivers/wheel_drive.hpp"
#include "jetswarm/fw/motor_hardware.hpp"
#include "jetswarm/fw/run_config.hpp"

namespace jetswarm::fw {

/// The wheels of the robot a RunConfig names. On the motor board: MotorHardware. On the sim board: every
/// request goes out as bus::Wheels (wheels/<id>/, on wheels_endpoint or else the frontend) for swarm-sim's
/// world. What `swarm-fw run`, its supervisor's stop path and `swarm-fw calibrate` drive.
class RobotWheels final : public drivers::WheelDrive {
 public:
  /// The motor board's errors name the bus and address; the sim board opens without one. `context` must
  /// outlive the wheels.
  static jetswarm::Result<std::unique_ptr<RobotWheels>> open(const RunConfig& config, HardwareOptions options,
                                                             zmq::context_t& context);
  RobotWheels(const RobotWheels&) = delete;
  RobotWheels& operator=(const RobotWheels&) = delete;

  /// m/s through the wheel calibration; the sim board clamps them to max_wheel_speed_mps and sends the
  /// duties a real board would get (drivers::sim_board_wheels).
  jetswarm::Result<> set_wheel_speeds(double left_mps, double right_mps) override;
  /// Raw duties -1..1 (the calibration programme); the sim board also sends the m/s the config's wheel
  /// calibration expects for them (for plots; the world moves by the duties).
  jetswarm::Result<> set_duties(double left_duty, double right_duty);
  jetswarm::Result<> stop() override;
  /// The motor board's slower wheel at max_duty; the sim board's is the config's max_wheel_speed_mps.
  double max_wheel_speed_mps() const override;

 private:
  explicit RobotWheels(const RunConfig& config)
      : board_(config.board), id_(config.app.id), sim_max_mps_(config.app.control.robot.max_wheel_speed_mps) {}
  void publish(double left_mps, double right_mps, double left_duty, double right_duty);

  BoardConfig board_;
  int id_;
  double sim_max_mps_;
  std::unique_ptr<bus::Publisher> sim_pub_;  // the sim board
  std::unique_ptr<MotorHardware> hardware_;  // the motor board
};

}  // namespace jetswarm::fw

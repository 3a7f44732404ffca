// The motor board a BoardConfig names, opened on /dev/i2c-N or, for --dry-run, on an emulated bus.
#pragma once

#include <memory>

#include "jetswarm/drivers/emulated_i2c_bus.hpp"
#include "jetswarm/drivers/i2c_bus.hpp"
#include "jetswarm/drivers/motor_board.hpp"
#include "jetswarm/drivers/wheel_drive.hpp"
#include "jetswarm/fw/robot_config.hpp"

namespace jetswarm::fw {

struct HardwareOptions {
  bool dry_run = false;         // emulated PCA9685 (and INA219 on waveshare) in-process instead of /dev/i2c-N
  drivers::I2cTraceSink trace;  // every transfer, from the first (--i2c-trace)
  drivers::Sleeper sleeper = drivers::real_sleeper();
  bool init = true;  // chip init + PWM frequency + stop; false: just stop() works (swarm-fw motor stop)
};

/// Owns the bus, the board and its calibration. Stops the motors when destroyed, so every path out of a
/// command or the run loop leaves them off.
class MotorHardware {
 public:
  /// Errors (naming the bus and address) for an I2C failure; for a sim board, an error saying it has none.
  static jetswarm::Result<std::unique_ptr<MotorHardware>> open(const BoardConfig& config, HardwareOptions options);
  ~MotorHardware();
  MotorHardware(const MotorHardware&) = delete;
  MotorHardware& operator=(const MotorHardware&) = delete;

  /// Wheel speeds in m/s through the calibration: what the control loop drives.
  drivers::WheelDrive& drive() {
    stopped_ = false;
    return *drive_;
  }
  /// Raw duties (bench tests).
  drivers::MotorBoard& board() {
    stopped_ = false;
    return *board_;
  }
  /// Every channel off (the destructor does this too unless the last thing done was a successful stop).
  jetswarm::Result<> stop();
  drivers::I2cBus& bus() { return *bus_; }
  const BoardConfig& config() const { return config_; }
  /// The emulated chip in a dry run (nullptr on hardware).
  const drivers::EmulatedPca9685* emulated_chip() const { return emulated_; }

 private:
  MotorHardware() = default;
  BoardConfig config_;
  std::unique_ptr<drivers::I2cBus> bus_;
  std::unique_ptr<drivers::MotorBoard> board_;
  std::unique_ptr<drivers::CalibratedMotorBoard> drive_;
  const drivers::EmulatedPca9685* emulated_ = nullptr;
  bool stopped_ = false;
};

/// The bus alone (i2c scan, battery): /dev/i2c-N, or in a dry run an emulated bus with the chips the
/// configured board carries (PCA9685 at its address and at the all-call 0x70; INA219 at 0x41 on waveshare).
jetswarm::Result<std::unique_ptr<drivers::I2cBus>> open_bus(const BoardConfig& config, bool dry_run,
                                                            const drivers::I2cTraceSink& trace,
                                                            const drivers::EmulatedPca9685** emulated_chip = nullptr);

}  // namespace jetswarm::fw

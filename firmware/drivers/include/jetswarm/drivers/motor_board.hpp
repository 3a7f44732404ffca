// A TB6612 dual H-bridge on PCA9685 channels: which channels drive which wheel (DESIGN §5 board maps).
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

#include "jetswarm/drivers/pca9685.hpp"

namespace jetswarm::drivers {

/// The supported boards (DESIGN §5):
///  - adafruit: NVIDIA JetBot's Adafruit DC Motor FeatherWing / MotorHAT (and older Waveshare), 0x60;
///  - waveshare: Waveshare JetBot AI Kit, newer revision, PWMs the TB6612 inputs directly, 0x60
///    (INA219 battery monitor at 0x41);
///  - waveshare_hat: Waveshare Motor Driver HAT, 0x40.
enum class BoardType { adafruit, waveshare, waveshare_hat };

/// "adafruit", "waveshare", "waveshare-hat" (the config and CLI names).
std::string_view board_name(BoardType type);
std::optional<BoardType> parse_board_type(std::string_view name);
/// The PCA9685 address the board ships with.
std::uint8_t default_address(BoardType type);

/// Which way a positive duty turns a wheel.
///
/// `stock` reproduces the stock JetBot software (jetbot/motor.py): a positive value runs the motor in the
/// Adafruit library's BACKWARD direction, i.e. IN1 low, IN2 high on the TB6612 (on the waveshare board:
/// PWM on ch1 / ch2 with ch0 / ch3 low, as its jetbot fork does). On a JetBot assembled per NVIDIA's
/// instructions that drives the robot forward. `reversed` flips one wheel, instead of swapping its wires.
enum class Polarity { stock, reversed };

/// What a zero duty does: coast (both bridge inputs low, motor terminals open) or brake (both high,
/// terminals shorted: TB6612 truth table "short brake").
enum class ZeroMode { coast, brake };

enum class Wheel { left, right };

/// The motor board: maps wheel duties in -1..1 to channel writes on its PCA9685. Owns the chip driver,
/// not the bus.
class MotorBoard {
 public:
  struct Options {
    Polarity left = Polarity::stock;
    Polarity right = Polarity::stock;
    ZeroMode zero = ZeroMode::coast;
  };

  MotorBoard(I2cBus& bus, BoardType type, std::uint8_t address, Options options, Sleeper sleeper = real_sleeper());

  /// Chip init (DESIGN §5 sequence), PWM frequency, then stop(). Call once before the first command.
  Result<> init(double pwm_frequency_hz = 1600.0);

  /// Duties in -1..1 (clamped); exactly zero gives the zero mode with the PWM channel full off. A
  /// non-finite duty stops both wheels and returns an error. A wheel whose command did not change since
  /// its last successful write is not rewritten.
  Result<> set_wheels(double left_duty, double right_duty);
  Result<> set_wheel(Wheel wheel, double duty);
  /// Both wheels: inputs low (coast) or high (short brake); PWM full off.
  Result<> coast();
  Result<> brake();
  /// Every PCA9685 channel full off (ALL_LED): both wheels coast. Always written.
  Result<> stop();

  BoardType type() const { return type_; }
  const Options& options() const { return options_; }
  Pca9685& chip() { return chip_; }

 private:
  enum class Drive { duty, coast, brake };
  Result<> write_wheel(Wheel wheel, Drive drive, double signed_duty);
  void forget_written() { written_[0].reset(), written_[1].reset(); }

  Pca9685 chip_;
  BoardType type_;
  Options options_;
  struct Written {
    Drive drive;
    double duty;
    bool operator==(const Written&) const = default;
  };
  std::optional<Written> written_[2];
};

}  // namespace jetswarm::drivers

// The robot config's [board] table: which motor board, where, and each wheel's polarity and calibration.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "jetswarm/config.hpp"
#include "jetswarm/drivers/motor_board.hpp"
#include "jetswarm/drivers/wheel_drive.hpp"

namespace jetswarm::fw {

/// The motor boards of jetswarm::drivers plus `sim`, which has no hardware (the run loop publishes the
/// wheel speeds on the bus instead).
enum class BoardKind { adafruit, waveshare, waveshare_hat, sim };

std::string_view board_kind_name(BoardKind kind);  // "adafruit", "waveshare", "waveshare-hat", "sim"
std::optional<BoardKind> parse_board_kind(std::string_view name);
/// The driver board type; nullopt for sim.
std::optional<drivers::BoardType> hardware_type(BoardKind kind);

struct BoardConfig {
  BoardKind kind = BoardKind::adafruit;
  int bus = 1;                          // /dev/i2c-N: Jetson Nano header pins 3/5 are bus 1, Orin Nano bus 7
  std::optional<std::uint8_t> address;  // unset: the board's own (0x60, or 0x40 for waveshare-hat)
  drivers::MotorBoard::Options motor;   // per-wheel polarity, zero mode
  drivers::WheelCalibration left;
  drivers::WheelCalibration right;
  double pwm_frequency_hz = 1600.0;  // the stock JetBot's request: prescale 3, 1526 Hz
  int i2c_retries = 3;

  /// `address`, or the board's default.
  std::uint8_t resolved_address() const;
};

/// Reads a [board] table (see firmware/app/robot.example.toml). Throws ConfigError whose what() reads
/// "FILE:LINE:COL: board.KEY: problem"; unknown keys are errors.
BoardConfig load_board_config(const ConfigNode& board);

/// The [board] table of a robot config file (defaults when the file has none); other tables are left to
/// their own loaders. Throws ConfigError.
BoardConfig load_board_config_file(const std::string& path);

}  // namespace jetswarm::fw

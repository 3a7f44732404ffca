#include "jetswarm/fw/robot_config.hpp"

#include <cmath>

namespace jetswarm::fw {

std::string_view board_kind_name(BoardKind kind) {
  if (kind == BoardKind::sim) return "sim";
  const auto type = hardware_type(kind);
  return type ? drivers::board_name(*type) : "?";
}

std::optional<BoardKind> parse_board_kind(std::string_view name) {
  if (name == "sim") return BoardKind::sim;
  const auto t = drivers::parse_board_type(name);
  if (!t) return std::nullopt;
  switch (*t) {
    case drivers::BoardType::adafruit: return BoardKind::adafruit;
    case drivers::BoardType::waveshare: return BoardKind::waveshare;
    case drivers::BoardType::waveshare_hat: return BoardKind::waveshare_hat;
  }
  return std::nullopt;
}

std::optional<drivers::BoardType> hardware_type(BoardKind kind) {
  switch (kind) {
    case BoardKind::adafruit: return drivers::BoardType::adafruit;
    case BoardKind::waveshare: return drivers::BoardType::waveshare;
    case BoardKind::waveshare_hat: return drivers::BoardType::waveshare_hat;
    case BoardKind::sim: return std::nullopt;
  }
  return std::nullopt;
}

std::uint8_t BoardConfig::resolved_address() const {
  if (address) return *address;
  const auto t = hardware_type(kind);
  return t ? drivers::default_address(*t) : std::uint8_t{0x60};
}

namespace {

drivers::WheelCalibration load_wheel(const ConfigNode& wheel, drivers::Polarity& polarity) {
  wheel.allow_only({"polarity", "gain_mps_per_duty", "dead_band_duty", "max_duty", "trim", "stop_below_mps"});
  const std::string p = wheel.string("polarity", "stock");
  if (p == "stock") {
    polarity = drivers::Polarity::stock;
  } else if (p == "reversed") {
    polarity = drivers::Polarity::reversed;
  } else {
    wheel.fail("polarity", "must be \"stock\" or \"reversed\", got \"" + p + "\"");
  }
  drivers::WheelCalibration c;
  c.gain_mps_per_duty = wheel.positive("gain_mps_per_duty", c.gain_mps_per_duty);
  c.max_duty = wheel.positive("max_duty", c.max_duty);
  if (c.max_duty > 1.0) wheel.fail("max_duty", "must be at most 1");
  c.dead_band_duty = wheel.non_negative("dead_band_duty", c.dead_band_duty);
  if (c.dead_band_duty >= c.max_duty) wheel.fail("dead_band_duty", "must be below max_duty");
  c.trim = wheel.number("trim", c.trim);
  if (!(std::abs(c.trim) < 0.5)) wheel.fail("trim", "must be between -0.5 and 0.5");
  c.stop_below_mps = wheel.non_negative("stop_below_mps", c.stop_below_mps);
  return c;
}

}  // namespace

BoardConfig load_board_config(const ConfigNode& board) {
  board.allow_only({"type", "bus", "address", "pwm_frequency_hz", "i2c_retries", "zero", "left", "right"});
  BoardConfig c;
  const std::string type = board.string("type", "adafruit");
  const auto kind = parse_board_kind(type);
  if (!kind) board.fail("type", "must be adafruit, waveshare, waveshare-hat or sim, got \"" + type + "\"");
  c.kind = *kind;
  const auto bus = board.integer("bus", c.bus);
  if (bus < 0 || bus > 255) board.fail("bus", "must be an I2C bus number 0..255 (the N of /dev/i2c-N)");
  c.bus = static_cast<int>(bus);
  if (board.has("address")) {
    const auto a = board.integer("address");
    if (a < 0x03 || a > 0x77) board.fail("address", "must be a 7-bit I2C address 0x03..0x77");
    c.address = static_cast<std::uint8_t>(a);
  }
  c.pwm_frequency_hz = board.positive("pwm_frequency_hz", c.pwm_frequency_hz);
  if (c.pwm_frequency_hz < 24.0 || c.pwm_frequency_hz > 1600.0) {
    board.fail("pwm_frequency_hz", "must be between 24 and 1600 (the PCA9685's range)");
  }
  const auto retries = board.integer("i2c_retries", c.i2c_retries);
  if (retries < 0 || retries > 10) board.fail("i2c_retries", "must be 0..10");
  c.i2c_retries = static_cast<int>(retries);
  const std::string zero = board.string("zero", "coast");
  if (zero == "coast") {
    c.motor.zero = drivers::ZeroMode::coast;
  } else if (zero == "brake") {
    c.motor.zero = drivers::ZeroMode::brake;
  } else {
    board.fail("zero", "must be \"coast\" or \"brake\", got \"" + zero + "\"");
  }
  if (auto left = board.find_table("left")) c.left = load_wheel(*left, c.motor.left);
  if (auto right = board.find_table("right")) c.right = load_wheel(*right, c.motor.right);
  return c;
}

BoardConfig load_board_config_file(const std::string& path) {
  const auto root = ConfigNode::parse_file(path);
  if (auto board = root.find_table("board")) return load_board_config(*board);
  return BoardConfig{};
}

}  // namespace jetswarm::fw

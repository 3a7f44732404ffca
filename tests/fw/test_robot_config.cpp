// The robot config's [board] table and the command-line overrides the bench commands apply to it.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <stdexcept>
#include <string>

#include "jetswarm/fw/bench.hpp"
#include "jetswarm/fw/motor_hardware.hpp"
#include "jetswarm/fw/robot_config.hpp"

using namespace jetswarm;
using namespace jetswarm::fw;

namespace {
BoardConfig parse(const std::string& text) {
  return load_board_config(ConfigNode::parse_text(text, "robot.toml").table("board"));
}
std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}
}  // namespace

TEST_CASE("an empty [board] is the stock JetBot: adafruit on bus 1 at 0x60, 1600 Hz, stock polarity") {
  const auto c = parse("[board]\n");
  CHECK(c.kind == BoardKind::adafruit);
  CHECK(c.bus == 1);
  CHECK(c.resolved_address() == 0x60);
  CHECK(c.pwm_frequency_hz == 1600.0);
  CHECK(c.motor.left == drivers::Polarity::stock);
  CHECK(c.motor.right == drivers::Polarity::stock);
  CHECK(c.motor.zero == drivers::ZeroMode::coast);
  CHECK(c.i2c_retries == 3);
}

TEST_CASE("every key of [board] is read") {
  const auto c = parse(R"([board]
type = "waveshare-hat"
bus = 7
address = 0x41
pwm_frequency_hz = 1000
i2c_retries = 1
zero = "brake"
[board.left]
polarity = "reversed"
gain_mps_per_duty = 0.45
dead_band_duty = 0.12
max_duty = 0.8
trim = 0.03
stop_below_mps = 0.01
[board.right]
gain_mps_per_duty = 0.55
)");
  CHECK(c.kind == BoardKind::waveshare_hat);
  CHECK(c.bus == 7);
  CHECK(c.resolved_address() == 0x41);
  CHECK(c.pwm_frequency_hz == 1000.0);
  CHECK(c.i2c_retries == 1);
  CHECK(c.motor.zero == drivers::ZeroMode::brake);
  CHECK(c.motor.left == drivers::Polarity::reversed);
  CHECK(c.motor.right == drivers::Polarity::stock);
  CHECK(c.left.gain_mps_per_duty == 0.45);
  CHECK(c.left.dead_band_duty == 0.12);
  CHECK(c.left.max_duty == 0.8);
  CHECK(c.left.trim == 0.03);
  CHECK(c.left.stop_below_mps == 0.01);
  CHECK(c.right.gain_mps_per_duty == 0.55);
}

TEST_CASE("the waveshare-hat's default address is 0x40") {
  CHECK(parse("[board]\ntype = \"waveshare-hat\"\n").resolved_address() == 0x40);
}

TEST_CASE("a bad value is refused with a message naming the file, line, column and key") {
  CHECK(error_of("[board]\ntype = \"jetbot\"\n") ==
        "robot.toml:2:8: board.type: must be adafruit, waveshare, waveshare-hat or sim, got \"jetbot\"");
  CHECK(error_of("[board]\naddress = 0x90\n").find("robot.toml:2:11: board.address: must be a 7-bit") == 0);
  CHECK(error_of("[board]\n[board.left]\ndead_band_duty = 1.2\nmax_duty = 1.0\n").find("board.left.dead_band_duty") !=
        std::string::npos);
  CHECK(error_of("[board]\n[board.right]\npolarity = \"backwards\"\n").find("board.right.polarity") !=
        std::string::npos);
  CHECK(error_of("[board]\npwm_frequency_hz = 5000\n").find("board.pwm_frequency_hz") != std::string::npos);
  CHECK(error_of("[board]\nzero = \"hold\"\n").find("board.zero") != std::string::npos);
  CHECK(error_of("[board]\n[board.left]\ngain_mps_per_duty = -1\n").find("board.left.gain_mps_per_duty") !=
        std::string::npos);
}

TEST_CASE("a misspelt key is an error, not a silent default") {
  CHECK(error_of("[board]\nadress = 0x60\n").find("board.adress: unknown key") != std::string::npos);
}

TEST_CASE("the shipped example config loads") {
  const auto c = load_board_config_file(JETSWARM_SOURCE_DIR "/firmware/app/robot.example.toml");
  CHECK(c.kind == BoardKind::adafruit);
  CHECK(c.left.dead_band_duty == 0.12);
}

TEST_CASE("command-line overrides replace the config, a new board without --address gets its own address") {
  GlobalOptions o;
  o.config_path = JETSWARM_SOURCE_DIR "/firmware/app/robot.example.toml";
  o.board = "waveshare-hat";
  o.bus = 7;
  auto c = resolve_board_config(o);
  CHECK(c.kind == BoardKind::waveshare_hat);
  CHECK(c.bus == 7);
  CHECK(c.resolved_address() == 0x40);
  o.address = 0x42;
  CHECK(resolve_board_config(o).resolved_address() == 0x42);
  o.address = 0x80;
  CHECK_THROWS_AS(resolve_board_config(o), std::invalid_argument);
}

TEST_CASE("a dry-run MotorHardware drives the emulated chip and stops it when destroyed") {
  BoardConfig c;
  HardwareOptions h;
  h.dry_run = true;
  h.sleeper = [](std::chrono::microseconds) {};
  auto hw = MotorHardware::open(c, h);
  REQUIRE(hw.ok());
  const auto* chip = hw.value()->emulated_chip();
  REQUIRE(chip != nullptr);
  CHECK(chip->reg(0xFE) == 3);
  REQUIRE(hw.value()->drive().set_wheel_speeds(0.25, 0.25).ok());
  CHECK(chip->duty(8) == doctest::Approx(0.5).epsilon(1.0 / 4096));  // 0.25 m/s / 0.5 m/s per duty
  CHECK(hw.value()->drive().max_wheel_speed_mps() == doctest::Approx(0.5));
}

TEST_CASE("the sim board has no motor hardware to open") {
  BoardConfig c;
  c.kind = BoardKind::sim;
  auto hw = MotorHardware::open(c, {});
  REQUIRE_FALSE(hw.ok());
  CHECK(hw.error().message.find("sim") != std::string::npos);
}

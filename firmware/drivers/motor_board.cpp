#include "jetswarm/drivers/motor_board.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <string>

namespace jetswarm::drivers {

namespace {

// Adafruit / Waveshare HAT: a PWM channel plus two direction inputs driven as logic levels.
struct PinBridge {
  int pwm;
  int in1;
  int in2;
};
// Waveshare JetBot board: the two TB6612 inputs are PWMed directly; one carries the PWM, the other is low.
struct DirectBridge {
  int positive_pwm;  // PWMed for a positive (stock-direction) duty
  int negative_pwm;
};

// DESIGN §5 board maps. Left is the stock software's motor 1, right its motor 2.
constexpr PinBridge kAdafruit[2] = {{8, 10, 9}, {13, 11, 12}};
constexpr PinBridge kWaveshareHat[2] = {{0, 1, 2}, {5, 3, 4}};
constexpr DirectBridge kWaveshare[2] = {{1, 0}, {2, 3}};

int index(Wheel w) { return w == Wheel::left ? 0 : 1; }

}  // namespace

std::string_view board_name(BoardType type) {
  switch (type) {
    case BoardType::adafruit: return "adafruit";
    case BoardType::waveshare: return "waveshare";
    case BoardType::waveshare_hat: return "waveshare-hat";
  }
  return "?";
}

std::optional<BoardType> parse_board_type(std::string_view name) {
  if (name == "adafruit") return BoardType::adafruit;
  if (name == "waveshare") return BoardType::waveshare;
  if (name == "waveshare-hat") return BoardType::waveshare_hat;
  return std::nullopt;
}

std::uint8_t default_address(BoardType type) { return type == BoardType::waveshare_hat ? 0x40 : 0x60; }

MotorBoard::MotorBoard(I2cBus& bus, BoardType type, std::uint8_t address, Options options, Sleeper sleeper)
    : chip_(bus, address, std::move(sleeper)), type_(type), options_(options) {}

Result<> MotorBoard::init(double pwm_frequency_hz) {
  forget_written();
  JETSWARM_TRY(chip_.init());
  JETSWARM_TRY(chip_.set_frequency(pwm_frequency_hz));
  return stop();
}

Result<> MotorBoard::stop() {
  forget_written();
  JETSWARM_TRY(chip_.all_off());
  written_[0] = written_[1] = Written{Drive::coast, 0.0};
  return {};
}

Result<> MotorBoard::coast() {
  JETSWARM_TRY(write_wheel(Wheel::left, Drive::coast, 0.0));
  return write_wheel(Wheel::right, Drive::coast, 0.0);
}

Result<> MotorBoard::brake() {
  JETSWARM_TRY(write_wheel(Wheel::left, Drive::brake, 0.0));
  return write_wheel(Wheel::right, Drive::brake, 0.0);
}

Result<> MotorBoard::set_wheel(Wheel wheel, double duty) {
  if (!std::isfinite(duty)) {
    auto stopped = stop();
    return Error{EINVAL, "motor board: non-finite duty for the " +
                             std::string(wheel == Wheel::left ? "left" : "right") + " wheel; motors stopped" +
                             (stopped.ok() ? "" : " (stop failed: " + stopped.error().message + ")")};
  }
  duty = std::clamp(duty, -1.0, 1.0);
  const Polarity polarity = wheel == Wheel::left ? options_.left : options_.right;
  if (polarity == Polarity::reversed) duty = -duty;
  if (duty == 0.0) return write_wheel(wheel, options_.zero == ZeroMode::brake ? Drive::brake : Drive::coast, 0.0);
  return write_wheel(wheel, Drive::duty, duty);
}

Result<> MotorBoard::set_wheels(double left_duty, double right_duty) {
  if (!std::isfinite(left_duty) || !std::isfinite(right_duty)) {
    return set_wheel(std::isfinite(left_duty) ? Wheel::right : Wheel::left, std::nan(""));
  }
  JETSWARM_TRY(set_wheel(Wheel::left, left_duty));
  return set_wheel(Wheel::right, right_duty);
}

Result<> MotorBoard::write_wheel(Wheel wheel, Drive drive, double signed_duty) {
  const int w = index(wheel);
  const Written command{drive, signed_duty};
  if (written_[w] == command) return {};
  written_[w].reset();  // unknown until this write succeeds
  const double magnitude = std::abs(signed_duty);
  Result<> r;
  if (type_ == BoardType::waveshare) {
    const DirectBridge& b = kWaveshare[w];
    switch (drive) {
      case Drive::coast:
        JETSWARM_TRY(chip_.set_pin(b.negative_pwm, false));
        r = chip_.set_pin(b.positive_pwm, false);
        break;
      case Drive::brake:
        JETSWARM_TRY(chip_.set_pin(b.negative_pwm, true));
        r = chip_.set_pin(b.positive_pwm, true);
        break;
      case Drive::duty: {
        // The idle input goes low first, so a reversal passes through coast, not through brake.
        const int pwm = signed_duty > 0 ? b.positive_pwm : b.negative_pwm;
        const int idle = signed_duty > 0 ? b.negative_pwm : b.positive_pwm;
        JETSWARM_TRY(chip_.set_pin(idle, false));
        r = chip_.set_duty(pwm, magnitude);
        break;
      }
    }
  } else {
    const PinBridge& b = type_ == BoardType::adafruit ? kAdafruit[w] : kWaveshareHat[w];
    // Order as the Adafruit library: PWM first, then the direction pins, the one going low first.
    switch (drive) {
      case Drive::coast:  // Adafruit RELEASE
        JETSWARM_TRY(chip_.set_duty(b.pwm, 0.0));
        JETSWARM_TRY(chip_.set_pin(b.in1, false));
        r = chip_.set_pin(b.in2, false);
        break;
      case Drive::brake:  // TB6612: IN1 = IN2 = high is short brake whatever PWM is
        JETSWARM_TRY(chip_.set_duty(b.pwm, 0.0));
        JETSWARM_TRY(chip_.set_pin(b.in1, true));
        r = chip_.set_pin(b.in2, true);
        break;
      case Drive::duty:
        JETSWARM_TRY(chip_.set_duty(b.pwm, magnitude));
        if (signed_duty > 0) {  // Adafruit BACKWARD: IN1 low, then IN2 high
          JETSWARM_TRY(chip_.set_pin(b.in1, false));
          r = chip_.set_pin(b.in2, true);
        } else {  // Adafruit FORWARD: IN2 low, then IN1 high
          JETSWARM_TRY(chip_.set_pin(b.in2, false));
          r = chip_.set_pin(b.in1, true);
        }
        break;
    }
  }
  if (r.ok()) written_[w] = command;
  return r;
}

}  // namespace jetswarm::drivers

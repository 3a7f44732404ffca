#include "jetswarm/drivers/pca9685.hpp"

#include <cerrno>
#include <cmath>
#include <thread>

namespace jetswarm::drivers {

using namespace pca9685;

Sleeper real_sleeper() {
  return [](std::chrono::microseconds d) { std::this_thread::sleep_for(d); };
}

Pca9685::Pca9685(I2cBus& bus, std::uint8_t address, Sleeper sleeper)
    : bus_(bus), address_(address), sleeper_(sleeper ? std::move(sleeper) : real_sleeper()) {}

Error Pca9685::bad_argument(const std::string& problem) const {
  return Error{EINVAL, "PCA9685 on " + describe_device(bus_, address_) + ": " + problem};
}

Result<> Pca9685::init() {
  JETSWARM_TRY(all_off());
  JETSWARM_TRY(write(kMode2, kOutDrv));
  JETSWARM_TRY(write(kMode1, kAllCall));
  sleeper_(kOscillatorSettle);
  auto mode1 = bus_.read_byte_data(address_, kMode1);
  if (!mode1.ok()) return mode1.error();
  JETSWARM_TRY(write(kMode1, static_cast<std::uint8_t>(mode1.value() & ~kSleep)));
  sleeper_(kOscillatorSettle);
  return {};
}

std::uint8_t Pca9685::prescale_for(double frequency_hz) {
  const double p = std::round(kOscillatorHz / (static_cast<double>(kCounts) * frequency_hz)) - 1.0;
  if (!(p >= kMinPrescale)) return kMinPrescale;  // also NaN
  if (p > 255.0) return 255;
  return static_cast<std::uint8_t>(p);
}

double Pca9685::frequency_for(std::uint8_t prescale) {
  return kOscillatorHz / (static_cast<double>(kCounts) * (static_cast<double>(prescale) + 1.0));
}

Result<> Pca9685::set_frequency(double frequency_hz) {
  // 24 Hz (prescale 255) .. 1526 Hz (prescale 3), with the rounding margin the formula allows; the stock
  // 1600 Hz request rounds to prescale 3, so it is accepted.
  if (!std::isfinite(frequency_hz) || frequency_hz < 23.0 || frequency_hz > 1700.0) {
    return bad_argument("PWM frequency " + std::to_string(frequency_hz) + " Hz is outside 24..1526 Hz");
  }
  const std::uint8_t prescale = prescale_for(frequency_hz);
  auto old = bus_.read_byte_data(address_, kMode1);
  if (!old.ok()) return old.error();
  const std::uint8_t old_mode = old.value();
  JETSWARM_TRY(write(kMode1, static_cast<std::uint8_t>((old_mode & 0x7F) | kSleep)));
  JETSWARM_TRY(write(kPreScale, prescale));
  JETSWARM_TRY(write(kMode1, old_mode));
  sleeper_(kOscillatorSettle);
  JETSWARM_TRY(write(kMode1, static_cast<std::uint8_t>(old_mode | kRestart)));
  frequency_hz_ = frequency_for(prescale);
  return {};
}

Result<> Pca9685::set_pwm(int channel, std::uint16_t on_counts, std::uint16_t off_counts) {
  if (channel < 0 || channel >= kChannels) {
    return bad_argument("channel " + std::to_string(channel) + " is outside 0..15");
  }
  if (on_counts > kCounts || off_counts > kCounts) {
    return bad_argument("channel " + std::to_string(channel) + ": counts above 4096");
  }
  const std::uint8_t base = channel_base(channel);
  JETSWARM_TRY(write(base, static_cast<std::uint8_t>(on_counts & 0xFF)));
  JETSWARM_TRY(write(static_cast<std::uint8_t>(base + 1), static_cast<std::uint8_t>(on_counts >> 8)));
  JETSWARM_TRY(write(static_cast<std::uint8_t>(base + 2), static_cast<std::uint8_t>(off_counts & 0xFF)));
  JETSWARM_TRY(write(static_cast<std::uint8_t>(base + 3), static_cast<std::uint8_t>(off_counts >> 8)));
  return {};
}

Result<> Pca9685::set_duty(int channel, double duty) {
  if (!std::isfinite(duty) || duty < 0.0 || duty > 1.0) {
    return bad_argument("channel " + std::to_string(channel) + ": duty " + std::to_string(duty) + " is outside 0..1");
  }
  const auto counts = static_cast<std::uint16_t>(std::lround(duty * kCounts));
  if (counts == 0) return set_pwm(channel, 0, kCounts);        // full off
  if (counts >= kCounts) return set_pwm(channel, kCounts, 0);  // full on
  return set_pwm(channel, 0, counts);
}

Result<> Pca9685::set_pin(int channel, bool high) {
  return high ? set_pwm(channel, kCounts, 0) : set_pwm(channel, 0, kCounts);
}

Result<> Pca9685::all_off() {
  // The stock code writes ALL_LED = (0, 0); the full-off bit (OFF_H bit 4, which wins over full on)
  // makes every output low unambiguously (datasheet 7.3.3).
  JETSWARM_TRY(write(kAllLedOnL, 0));
  JETSWARM_TRY(write(kAllLedOnH, 0));
  JETSWARM_TRY(write(kAllLedOffL, 0));
  JETSWARM_TRY(write(kAllLedOffH, kFullBit));
  return {};
}

}  // namespace jetswarm::drivers

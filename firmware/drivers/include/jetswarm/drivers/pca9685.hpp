// NXP PCA9685 16-channel 12-bit PWM controller (datasheet rev. 4, 2015), as the motor boards use it.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>

#include "jetswarm/drivers/i2c_bus.hpp"

namespace jetswarm::drivers {

/// Register map (datasheet 7.3, Table 4) and bits (Tables 5, 6, 7); DESIGN §5.
namespace pca9685 {
constexpr std::uint8_t kMode1 = 0x00;
constexpr std::uint8_t kMode2 = 0x01;
constexpr std::uint8_t kLed0OnL = 0x06;  // channel n: 0x06 + 4n: ON_L, ON_H, OFF_L, OFF_H
constexpr std::uint8_t kAllLedOnL = 0xFA;
constexpr std::uint8_t kAllLedOnH = 0xFB;
constexpr std::uint8_t kAllLedOffL = 0xFC;
constexpr std::uint8_t kAllLedOffH = 0xFD;
constexpr std::uint8_t kPreScale = 0xFE;  // writable only while MODE1.SLEEP is set

constexpr std::uint8_t kRestart = 0x80;        // MODE1 bit 7
constexpr std::uint8_t kAutoIncrement = 0x20;  // MODE1 bit 5 (not used: one register per write, traceable)
constexpr std::uint8_t kSleep = 0x10;          // MODE1 bit 4: oscillator off
constexpr std::uint8_t kAllCall = 0x01;        // MODE1 bit 0: answer the all-call address 0x70
constexpr std::uint8_t kOutDrv = 0x04;         // MODE2 bit 2: totem-pole outputs
constexpr std::uint8_t kFullBit = 0x10;        // bit 4 of LEDn_ON_H (full on) and LEDn_OFF_H (full off; wins)

constexpr std::uint8_t kAllCallAddress = 0x70;
constexpr double kOscillatorHz = 25e6;  // internal oscillator
constexpr int kChannels = 16;
constexpr std::uint16_t kCounts = 4096;   // one PWM period; 4096 as an ON or OFF count sets the full bit
constexpr std::uint8_t kMinPrescale = 3;  // datasheet 7.3.5: the hardware forces >= 3
constexpr std::chrono::microseconds kOscillatorSettle{5000};  // 500 us minimum; the stock code waits 5 ms

inline constexpr std::uint8_t channel_base(int channel) { return static_cast<std::uint8_t>(kLed0OnL + 4 * channel); }
}  // namespace pca9685

/// Waits; injected so tests do not sleep for real.
using Sleeper = std::function<void(std::chrono::microseconds)>;
/// std::this_thread::sleep_for.
Sleeper real_sleeper();

/// One PCA9685 at one address. Knows its registers; nothing about motors.
class Pca9685 {
 public:
  Pca9685(I2cBus& bus, std::uint8_t address, Sleeper sleeper = real_sleeper());

  /// The stock JetBot/Adafruit sequence (DESIGN §5): all channels off, MODE2 = OUTDRV, MODE1 = ALLCALL,
  /// wait 5 ms, clear SLEEP (read-modify-write), wait 5 ms.
  Result<> init();

  /// prescale = round(25 MHz / (4096 f)) - 1, clamped to 3..255 (datasheet 7.3.5, eq. 1). 1600 Hz -> 3.
  static std::uint8_t prescale_for(double frequency_hz);
  /// The frequency a prescale gives: 25 MHz / (4096 (prescale + 1)). Prescale 3 -> 1525.9 Hz.
  static double frequency_for(std::uint8_t prescale);

  /// PRE_SCALE is writable only while asleep: MODE1 = (old & 0x7F) | SLEEP, PRE_SCALE, MODE1 = old,
  /// wait 5 ms, MODE1 = old | RESTART. Frequencies outside 24..1526 Hz are refused.
  Result<> set_frequency(double frequency_hz);
  /// What the last set_frequency gave (0 before one).
  double frequency_hz() const { return frequency_hz_; }

  /// LEDn_ON/OFF in counts 0..4096 (4096 sets the full-on / full-off bit), written ON_L, ON_H, OFF_L, OFF_H.
  Result<> set_pwm(int channel, std::uint16_t on_counts, std::uint16_t off_counts);
  /// Duty 0..1 as OFF = round(duty 4096) with ON = 0; exactly 0 is full off, exactly 1 full on.
  Result<> set_duty(int channel, double duty);
  /// A logic level: high = (ON 4096, OFF 0), low = (ON 0, OFF 4096), as the stock code's setPin.
  Result<> set_pin(int channel, bool high);
  /// Every channel full off at once through ALL_LED (0xFA-0xFD).
  Result<> all_off();

  I2cBus& bus() { return bus_; }
  std::uint8_t address() const { return address_; }

 private:
  Result<> write(std::uint8_t reg, std::uint8_t value) { return bus_.write_byte_data(address_, reg, value); }
  Error bad_argument(const std::string& problem) const;

  I2cBus& bus_;
  std::uint8_t address_;
  Sleeper sleeper_;
  double frequency_hz_ = 0.0;
};

}  // namespace jetswarm::drivers

#include "jetswarm/drivers/emulated_i2c_bus.hpp"

#include <cerrno>
#include <cmath>

#include "jetswarm/drivers/ina219.hpp"
#include "jetswarm/drivers/pca9685.hpp"

namespace jetswarm::drivers {

std::uint16_t EmulatedChip::read_word(std::uint8_t reg) {
  const std::uint8_t lo = read_byte(reg);
  const std::uint8_t hi = read_byte(static_cast<std::uint8_t>(reg + 1));
  return static_cast<std::uint16_t>(lo | (hi << 8));
}

void EmulatedChip::write_word(std::uint8_t reg, std::uint16_t value) {
  write_byte(reg, static_cast<std::uint8_t>(value & 0xFF));
  write_byte(static_cast<std::uint8_t>(reg + 1), static_cast<std::uint8_t>(value >> 8));
}

EmulatedPca9685::EmulatedPca9685() {
  using namespace pca9685;
  regs_[kMode1] = kSleep | kAllCall;
  regs_[kMode2] = kOutDrv;
  regs_[kPreScale] = 0x1E;                                                         // 200 Hz
  for (int ch = 0; ch < kChannels; ++ch) regs_[channel_base(ch) + 3u] = kFullBit;  // LEDn_OFF_H reset value
}

std::uint8_t EmulatedPca9685::read_byte(std::uint8_t reg) {
  if (reg >= pca9685::kAllLedOnL && reg <= pca9685::kAllLedOffH) return 0;  // write-only (7.3.4)
  return regs_[reg];
}

void EmulatedPca9685::write_byte(std::uint8_t reg, std::uint8_t value) {
  using namespace pca9685;
  if (reg == kPreScale) {
    if ((regs_[kMode1] & kSleep) != 0) regs_[reg] = value;  // blocked while awake (7.3.5)
    return;
  }
  if (reg == kMode1) {
    regs_[reg] = static_cast<std::uint8_t>(value & ~kRestart);  // writing 1 to RESTART clears it (7.3.1.1)
    return;
  }
  if (reg >= kAllLedOnL && reg <= kAllLedOffH) {
    for (int ch = 0; ch < kChannels; ++ch)
      regs_[static_cast<std::size_t>(channel_base(ch) + (reg - kAllLedOnL))] = value;
    return;
  }
  regs_[reg] = value;
}

std::uint16_t EmulatedPca9685::on_counts(int channel) const {
  const std::uint8_t base = pca9685::channel_base(channel);
  if ((regs_[base + 1u] & pca9685::kFullBit) != 0) return pca9685::kCounts;
  return static_cast<std::uint16_t>(regs_[base] | ((regs_[base + 1u] & 0x0F) << 8));
}

std::uint16_t EmulatedPca9685::off_counts(int channel) const {
  const std::uint8_t base = pca9685::channel_base(channel);
  if ((regs_[base + 3u] & pca9685::kFullBit) != 0) return pca9685::kCounts;
  return static_cast<std::uint16_t>(regs_[base + 2u] | ((regs_[base + 3u] & 0x0F) << 8));
}

double EmulatedPca9685::duty(int channel) const {
  const std::uint16_t on = on_counts(channel);
  const std::uint16_t off = off_counts(channel);
  if (off == pca9685::kCounts) return 0.0;
  if (on == pca9685::kCounts) return 1.0;
  const int high = (static_cast<int>(off) - static_cast<int>(on) + 4096) % 4096;
  return static_cast<double>(high) / 4096.0;
}

namespace {
std::uint16_t swap_bytes(std::uint16_t w) { return static_cast<std::uint16_t>((w >> 8) | (w << 8)); }
}  // namespace

EmulatedIna219::EmulatedIna219() {
  regs_[ina219::kConfig] = 0x399F;  // power-on reset value
  set_battery(11.7, 0.35);
}

void EmulatedIna219::set_battery(double bus_voltage_v, double current_a) {
  current_a_ = current_a;
  const auto mv4 = static_cast<std::uint16_t>(std::lround(bus_voltage_v / ina219::kBusVoltageLsbV));
  regs_[ina219::kBusVoltage] = static_cast<std::uint16_t>((mv4 << 3) | 0x2);  // CNVR set
}

std::uint16_t EmulatedIna219::read_word(std::uint8_t reg) {
  std::uint16_t value = reg < regs_.size() ? regs_[reg] : 0;
  if (reg == ina219::kCurrent) {
    // The current register stays 0 until the calibration register is programmed (datasheet 8.5.1).
    const double lsb_a = regs_[ina219::kCalibration] == 0
                             ? 0.0
                             : ina219::kCurrentLsbA * ina219::kCalibrationValue / regs_[ina219::kCalibration];
    value = lsb_a == 0.0 ? 0 : static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(current_a_ / lsb_a)));
  }
  return swap_bytes(value);  // MSB first on the wire, SMBus takes the first byte as the low one
}

void EmulatedIna219::write_word(std::uint8_t reg, std::uint16_t value) {
  if (reg == ina219::kConfig || reg == ina219::kCalibration) regs_[reg] = swap_bytes(value);
}

EmulatedChip* EmulatedI2cBus::find(std::uint8_t address) {
  auto it = chips_.find(address);
  return it == chips_.end() ? nullptr : it->second.get();
}

Error EmulatedI2cBus::nack(std::uint8_t address) const {
  return Error{ENXIO, describe_device(*this, address) + ": no device acknowledged (nothing emulated there)"};
}

Result<> EmulatedI2cBus::do_write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) {
  auto* chip = find(address);
  if (chip == nullptr) return nack(address);
  chip->write_byte(reg, value);
  return {};
}

Result<std::uint8_t> EmulatedI2cBus::do_read_byte_data(std::uint8_t address, std::uint8_t reg) {
  auto* chip = find(address);
  if (chip == nullptr) return nack(address);
  return chip->read_byte(reg);
}

Result<> EmulatedI2cBus::do_write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value) {
  auto* chip = find(address);
  if (chip == nullptr) return nack(address);
  chip->write_word(reg, value);
  return {};
}

Result<std::uint16_t> EmulatedI2cBus::do_read_word_data(std::uint8_t address, std::uint8_t reg) {
  auto* chip = find(address);
  if (chip == nullptr) return nack(address);
  return chip->read_word(reg);
}

Result<ProbeResult> EmulatedI2cBus::do_probe(std::uint8_t address) {
  return find(address) == nullptr ? ProbeResult::absent : ProbeResult::present;
}

}  // namespace jetswarm::drivers

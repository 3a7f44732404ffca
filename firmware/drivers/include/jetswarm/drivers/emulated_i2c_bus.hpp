// In-process models of the chips behind an I2cBus, for --dry-run and for the tests' fake /dev/i2c-N.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>

#include "jetswarm/drivers/i2c_bus.hpp"

namespace jetswarm::drivers {

/// A chip's register file as seen over SMBus.
class EmulatedChip {
 public:
  virtual ~EmulatedChip() = default;
  virtual std::uint8_t read_byte(std::uint8_t reg) = 0;
  virtual void write_byte(std::uint8_t reg, std::uint8_t value) = 0;
  /// SMBus word: the first byte on the wire is the low byte. Default: two consecutive byte registers.
  virtual std::uint16_t read_word(std::uint8_t reg);
  virtual void write_word(std::uint8_t reg, std::uint16_t value);
  /// SMBus receive byte (used by probes).
  virtual std::uint8_t receive_byte() { return 0; }
};

/// PCA9685 register file with the behaviour the driver relies on (datasheet 7.3): power-on MODE1 = 0x11
/// (SLEEP | ALLCALL), MODE2 = 0x04, PRE_SCALE = 0x1E; PRE_SCALE ignores writes unless SLEEP is set;
/// ALL_LED writes go to every channel and read back 0; RESTART reads back 0.
class EmulatedPca9685 final : public EmulatedChip {
 public:
  EmulatedPca9685();
  std::uint8_t read_byte(std::uint8_t reg) override;
  void write_byte(std::uint8_t reg, std::uint8_t value) override;

  std::uint8_t reg(std::uint8_t r) const { return regs_[r]; }
  std::uint16_t on_counts(int channel) const;   // 4096 when the full-on bit is set
  std::uint16_t off_counts(int channel) const;  // 4096 when the full-off bit is set
  /// The output's duty 0..1 (full off wins over full on).
  double duty(int channel) const;

 private:
  std::array<std::uint8_t, 256> regs_{};
};

/// INA219 with a settable battery; registers big-endian on the wire (datasheet 8.5.1).
class EmulatedIna219 final : public EmulatedChip {
 public:
  EmulatedIna219();
  std::uint8_t read_byte(std::uint8_t) override { return 0; }
  void write_byte(std::uint8_t, std::uint8_t) override {}
  std::uint16_t read_word(std::uint8_t reg) override;
  void write_word(std::uint8_t reg, std::uint16_t value) override;

  void set_battery(double bus_voltage_v, double current_a);
  std::uint16_t reg(std::uint8_t r) const { return r < regs_.size() ? regs_[r] : 0; }

 private:
  std::array<std::uint16_t, 6> regs_{};
  double current_a_ = 0.0;
};

/// A bus whose devices are EmulatedChips. Unattached addresses NACK (ENXIO), as on a real bus.
class EmulatedI2cBus final : public I2cBus {
 public:
  explicit EmulatedI2cBus(int number) : I2cBus(number) {}
  void attach(std::uint8_t address, std::shared_ptr<EmulatedChip> chip) { chips_[address] = std::move(chip); }
  std::string name() const override { return "emulated i2c-" + std::to_string(number()); }

 protected:
  Result<> do_write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) override;
  Result<std::uint8_t> do_read_byte_data(std::uint8_t address, std::uint8_t reg) override;
  Result<> do_write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value) override;
  Result<std::uint16_t> do_read_word_data(std::uint8_t address, std::uint8_t reg) override;
  Result<ProbeResult> do_probe(std::uint8_t address) override;

 private:
  EmulatedChip* find(std::uint8_t address);
  Error nack(std::uint8_t address) const;
  std::map<std::uint8_t, std::shared_ptr<EmulatedChip>> chips_;
};

}  // namespace jetswarm::drivers

// The real bus: /dev/i2c-N through libi2c's i2c_smbus_* helpers (i2c-tools >= 4.0, <i2c/smbus.h>).
#pragma once

#include <memory>

#include "jetswarm/drivers/i2c_bus.hpp"

namespace jetswarm::drivers {

struct LinuxI2cOptions {
  /// Extra attempts after a failed transfer (a transfer is tried 1 + retries times) before the error is
  /// returned; the caller then stops the robot. Only transient errors are retried (EREMOTEIO, ENXIO, EIO,
  /// ETIMEDOUT, EAGAIN).
  int retries = 3;
};

/// /dev/i2c-N. Errors name the bus and the address and say what to check; see docs/HARDWARE.md.
class LinuxI2cBus final : public I2cBus {
 public:
  /// Opens /dev/i2c-<bus_number>. ENOENT (no such bus) and EACCES (not in the i2c group) give a hint.
  static Result<std::unique_ptr<LinuxI2cBus>> open(int bus_number, LinuxI2cOptions options = {});
  ~LinuxI2cBus() override;

  std::string name() const override;
  int retries() const { return retries_; }

 protected:
  Result<> do_write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) override;
  Result<std::uint8_t> do_read_byte_data(std::uint8_t address, std::uint8_t reg) override;
  Result<> do_write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value) override;
  Result<std::uint16_t> do_read_word_data(std::uint8_t address, std::uint8_t reg) override;
  Result<ProbeResult> do_probe(std::uint8_t address) override;

 private:
  LinuxI2cBus(int bus_number, int fd, int retries);
  Result<> select(std::uint8_t address);  // ioctl(I2C_SLAVE), skipped when already selected
  /// Runs `op` (an i2c_smbus_* call returning a value >= 0 or -errno) with retries.
  template <class Op>
  Result<int> transfer(std::uint8_t address, const std::string& what, Op op);

  int fd_;
  int selected_address_ = -1;
  int retries_;
};

/// The errno's symbolic name ("EREMOTEIO") and strerror text, plus what to check for the common ones.
std::string describe_errno(int code);

}  // namespace jetswarm::drivers

// A fake /dev/i2c-N at the system-call boundary: the test binary is linked with
// -Wl,--wrap=open,--wrap=ioctl,--wrap=close and a static libi2c, so our LinuxI2cBus and libi2c's own
// ioctl(I2C_SMBUS) land here. Behind each fake fd sit the drivers' EmulatedChip register models.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "jetswarm/drivers/emulated_i2c_bus.hpp"

namespace fake {

/// One SMBus transfer as libi2c put it into ioctl(I2C_SMBUS).
struct Transfer {
  int bus = 0;
  std::uint8_t address = 0;
  bool read = false;
  std::uint8_t command = 0;  // the register
  int size = 0;              // I2C_SMBUS_BYTE, _BYTE_DATA, _WORD_DATA
  std::uint16_t data = 0;    // byte, or SMBus word (first byte on the wire is the low byte)
  int failed_errno = 0;
};

/// A byte write as (register, value).
using RegWrite = std::pair<std::uint8_t, std::uint8_t>;

class I2cDevices {
 public:
  static I2cDevices& instance();

  /// Forgets every bus, chip, transfer and injected failure.
  void reset();
  /// /dev/i2c-<bus> exists (and opens, unless deny_open).
  void add_bus(int bus) { buses_[bus]; }
  void deny_open(int bus, int err) { buses_[bus].open_errno = err; }
  void attach(int bus, std::uint8_t address, std::shared_ptr<jetswarm::drivers::EmulatedChip> chip) {
    buses_[bus].chips[address] = std::move(chip);
  }
  /// The next `count` SMBus transfers fail with `err` (EREMOTEIO, ENXIO, ...), the device untouched.
  void fail_next(int count, int err) {
    fail_count_ = count;
    fail_errno_ = err;
  }

  const std::vector<Transfer>& transfers() const { return transfers_; }
  /// The byte-data writes to `address`, in order.
  std::vector<RegWrite> writes(std::uint8_t address) const;
  void clear_transfers() { transfers_.clear(); }
  int slave_ioctls() const { return slave_ioctls_; }
  int open_fds() const { return static_cast<int>(fds_.size()); }

  // Called by the wrappers.
  bool is_fake(int fd) const { return fds_.count(fd) != 0; }
  int open_bus(const char* path);
  int ioctl(int fd, unsigned long request, void* arg);
  void close_fd(int fd) { fds_.erase(fd); }

 private:
  struct Bus {
    int open_errno = 0;
    std::map<std::uint8_t, std::shared_ptr<jetswarm::drivers::EmulatedChip>> chips;
  };
  struct Fd {
    int bus = 0;
    int address = -1;
  };
  std::map<int, Bus> buses_;
  std::map<int, Fd> fds_;
  std::vector<Transfer> transfers_;
  int slave_ioctls_ = 0;
  int fail_count_ = 0;
  int fail_errno_ = 0;
};

}  // namespace fake

#include "jetswarm/drivers/linux_i2c_bus.hpp"

#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

// <i2c/smbus.h> (libi2c, i2c-tools >= 4.0) has no extern "C" of its own (DESIGN §5).
extern "C" {
#include <i2c/smbus.h>
}

namespace jetswarm::drivers {

namespace {

const char* errno_name(int code) {
  switch (code) {
    case EREMOTEIO: return "EREMOTEIO";
    case ENXIO: return "ENXIO";
    case EIO: return "EIO";
    case ETIMEDOUT: return "ETIMEDOUT";
    case EAGAIN: return "EAGAIN";
    case EBUSY: return "EBUSY";
    case ENOENT: return "ENOENT";
    case EACCES: return "EACCES";
    case EPERM: return "EPERM";
    case ENODEV: return "ENODEV";
    case ENOTTY: return "ENOTTY";
    case EOPNOTSUPP: return "EOPNOTSUPP";
    case EINVAL: return "EINVAL";
    case EBADF: return "EBADF";
    default: return "errno";
  }
}

bool transient(int code) {
  return code == EREMOTEIO || code == ENXIO || code == EIO || code == ETIMEDOUT || code == EAGAIN;
}

}  // namespace

std::string describe_errno(int code) {
  std::string s = std::string(std::strerror(code)) + " (" + errno_name(code) + ")";
  switch (code) {
    case EREMOTEIO:
    case ENXIO:
      return s + ": no device acknowledged; check the wiring, the board's power, the board type and --address";
    case ETIMEDOUT: return s + ": the bus timed out; is SDA or SCL held low? check the wiring";
    case EBUSY: return s + ": a kernel driver owns this address";
    case ENOENT:
      return s +
             ": no such I2C bus; list them with ls /dev/i2c-* (Jetson Nano header pins 3/5: bus 1, Orin Nano: bus 7;"
             " on a PC: sudo modprobe i2c-dev)";
    case EACCES:
    case EPERM:
      return s +
             ": add the user to the i2c group (sudo usermod -aG i2c $USER, then log in again); see docs/HARDWARE.md";
    default: return s;
  }
}

LinuxI2cBus::LinuxI2cBus(int bus_number, int fd, int retries) : I2cBus(bus_number), fd_(fd), retries_(retries) {}

LinuxI2cBus::~LinuxI2cBus() { ::close(fd_); }

std::string LinuxI2cBus::name() const { return "/dev/i2c-" + std::to_string(number()); }

Result<std::unique_ptr<LinuxI2cBus>> LinuxI2cBus::open(int bus_number, LinuxI2cOptions options) {
  const std::string path = "/dev/i2c-" + std::to_string(bus_number);
  if (bus_number < 0) return Error{EINVAL, "i2c bus " + std::to_string(bus_number) + ": bus numbers start at 0"};
  if (options.retries < 0) options.retries = 0;
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    const int code = errno;
    return Error{code,
                 "i2c bus " + std::to_string(bus_number) + " (" + path + "): cannot open: " + describe_errno(code)};
  }
  return std::unique_ptr<LinuxI2cBus>(new LinuxI2cBus(bus_number, fd, options.retries));
}

Result<> LinuxI2cBus::select(std::uint8_t address) {
  if (selected_address_ == address) return {};
  // I2C_SLAVE (not I2C_SLAVE_FORCE): a kernel driver that owns the address is reported, not overridden.
  if (::ioctl(fd_, I2C_SLAVE, static_cast<unsigned long>(address)) < 0) {
    const int code = errno;
    selected_address_ = -1;
    return Error{code, describe_device(*this, address) + ": cannot select the address: " + describe_errno(code)};
  }
  selected_address_ = address;
  return {};
}

template <class Op>
Result<int> LinuxI2cBus::transfer(std::uint8_t address, const std::string& what, Op op) {
  JETSWARM_TRY(select(address));
  int code = 0;
  int attempts = 0;
  for (; attempts <= retries_; ++attempts) {
    const int r = op();
    if (r >= 0) return r;
    code = -r;
    if (!transient(code)) {
      ++attempts;
      break;
    }
  }
  return Error{code, describe_device(*this, address) + ": " + what + " failed after " + std::to_string(attempts) +
                         (attempts == 1 ? " attempt: " : " attempts: ") + describe_errno(code)};
}

Result<> LinuxI2cBus::do_write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) {
  auto r = transfer(address, "writing " + hex8(value) + " to register " + hex8(reg),
                    [&] { return i2c_smbus_write_byte_data(fd_, reg, value); });
  if (!r.ok()) return r.error();
  return {};
}

Result<std::uint8_t> LinuxI2cBus::do_read_byte_data(std::uint8_t address, std::uint8_t reg) {
  auto r = transfer(address, "reading register " + hex8(reg), [&] { return i2c_smbus_read_byte_data(fd_, reg); });
  if (!r.ok()) return r.error();
  return static_cast<std::uint8_t>(r.value() & 0xFF);
}

Result<> LinuxI2cBus::do_write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value) {
  auto r = transfer(address, "writing a word to register " + hex8(reg),
                    [&] { return i2c_smbus_write_word_data(fd_, reg, value); });
  if (!r.ok()) return r.error();
  return {};
}

Result<std::uint16_t> LinuxI2cBus::do_read_word_data(std::uint8_t address, std::uint8_t reg) {
  auto r = transfer(address, "reading a word from register " + hex8(reg),
                    [&] { return i2c_smbus_read_word_data(fd_, reg); });
  if (!r.ok()) return r.error();
  return static_cast<std::uint16_t>(r.value() & 0xFFFF);
}

Result<ProbeResult> LinuxI2cBus::do_probe(std::uint8_t address) {
  auto sel = select(address);
  if (!sel.ok()) {
    if (sel.error().code == EBUSY) return ProbeResult::busy;
    return sel.error();
  }
  const int r = i2c_smbus_read_byte(fd_);
  if (r >= 0) return ProbeResult::present;
  if (transient(-r)) return ProbeResult::absent;
  return Error{-r, describe_device(*this, address) + ": probe failed: " + describe_errno(-r)};
}

}  // namespace jetswarm::drivers

#include "fake_i2c_dev.hpp"

#include <fcntl.h>
#include <linux/i2c-dev.h>
#include <linux/i2c.h>
#include <sys/types.h>

#include <cerrno>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <string>

extern "C" {
int __real_open(const char* path, int flags, ...);
int __real_ioctl(int fd, unsigned long request, ...);
int __real_close(int fd);

int __wrap_open(const char* path, int flags, ...) {
  if (path != nullptr && std::strncmp(path, "/dev/i2c-", 9) == 0) return fake::I2cDevices::instance().open_bus(path);
  mode_t mode = 0;
  if ((flags & O_CREAT) != 0 || (flags & O_TMPFILE) == O_TMPFILE) {
    va_list ap;
    va_start(ap, flags);
    mode = va_arg(ap, mode_t);
    va_end(ap);
  }
  return __real_open(path, flags, mode);
}

int __wrap_ioctl(int fd, unsigned long request, ...) {
  va_list ap;
  va_start(ap, request);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  auto& devices = fake::I2cDevices::instance();
  if (devices.is_fake(fd)) return devices.ioctl(fd, request, arg);
  return __real_ioctl(fd, request, arg);
}

int __wrap_close(int fd) {
  auto& devices = fake::I2cDevices::instance();
  if (devices.is_fake(fd)) devices.close_fd(fd);
  return __real_close(fd);  // fake fds are real descriptors of /dev/null, so numbers never collide
}
}

namespace fake {

I2cDevices& I2cDevices::instance() {
  static I2cDevices devices;
  return devices;
}

void I2cDevices::reset() {
  buses_.clear();
  transfers_.clear();
  slave_ioctls_ = 0;
  fail_count_ = 0;
  fail_errno_ = 0;
}

std::vector<RegWrite> I2cDevices::writes(std::uint8_t address) const {
  std::vector<RegWrite> out;
  for (const auto& t : transfers_) {
    if (!t.read && t.size == I2C_SMBUS_BYTE_DATA && t.address == address && t.failed_errno == 0) {
      out.emplace_back(t.command, static_cast<std::uint8_t>(t.data));
    }
  }
  return out;
}

int I2cDevices::open_bus(const char* path) {
  const int bus = std::atoi(path + 9);
  auto it = buses_.find(bus);
  if (it == buses_.end()) {
    errno = ENOENT;
    return -1;
  }
  if (it->second.open_errno != 0) {
    errno = it->second.open_errno;
    return -1;
  }
  const int fd = __real_open("/dev/null", O_RDWR | O_CLOEXEC);
  if (fd >= 0) fds_[fd] = Fd{bus, -1};
  return fd;
}

int I2cDevices::ioctl(int fd, unsigned long request, void* arg) {
  Fd& f = fds_.at(fd);
  Bus& bus = buses_[f.bus];
  if (request == I2C_SLAVE || request == I2C_SLAVE_FORCE) {
    ++slave_ioctls_;
    const auto address = reinterpret_cast<std::uintptr_t>(arg);
    if (address > 0x7F) {
      errno = EINVAL;
      return -1;
    }
    f.address = static_cast<int>(address);
    return 0;
  }
  if (request == I2C_FUNCS) {
    *static_cast<unsigned long*>(arg) = I2C_FUNC_SMBUS_EMUL;
    return 0;
  }
  if (request != I2C_SMBUS) {
    errno = ENOTTY;
    return -1;
  }
  auto* args = static_cast<i2c_smbus_ioctl_data*>(arg);
  Transfer t;
  t.bus = f.bus;
  t.address = static_cast<std::uint8_t>(f.address);
  t.read = args->read_write == I2C_SMBUS_READ;
  t.command = args->command;
  t.size = static_cast<int>(args->size);
  if (!t.read && args->data != nullptr) {
    t.data = args->size == I2C_SMBUS_WORD_DATA ? args->data->word : args->data->byte;
  }
  auto chip_it = bus.chips.find(t.address);
  if (f.address < 0 || chip_it == bus.chips.end()) {
    t.failed_errno = EREMOTEIO;  // no ACK: what the Tegra I2C controller reports
  } else if (fail_count_ > 0) {
    --fail_count_;
    t.failed_errno = fail_errno_;
  }
  if (t.failed_errno != 0) {
    transfers_.push_back(t);
    errno = t.failed_errno;
    return -1;
  }
  auto& chip = *chip_it->second;
  switch (args->size) {
    case I2C_SMBUS_QUICK: break;
    case I2C_SMBUS_BYTE:
      if (t.read) t.data = args->data->byte = chip.receive_byte();
      break;
    case I2C_SMBUS_BYTE_DATA:
      if (t.read) {
        t.data = args->data->byte = chip.read_byte(t.command);
      } else {
        chip.write_byte(t.command, args->data->byte);
      }
      break;
    case I2C_SMBUS_WORD_DATA:
      if (t.read) {
        t.data = args->data->word = chip.read_word(t.command);
      } else {
        chip.write_word(t.command, args->data->word);
      }
      break;
    default: errno = EOPNOTSUPP; return -1;
  }
  transfers_.push_back(t);
  return 0;
}

}  // namespace fake

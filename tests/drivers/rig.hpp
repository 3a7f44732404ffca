// Test rig: a fake /dev/i2c-1 with a PCA9685 at `address` (and its all-call 0x70) and an INA219 at 0x41.
#pragma once

#include <doctest/doctest.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "fake_i2c_dev.hpp"
#include "jetswarm/drivers/emulated_i2c_bus.hpp"
#include "jetswarm/drivers/linux_i2c_bus.hpp"
#include "jetswarm/drivers/pca9685.hpp"

namespace fake {

struct Rig {
  std::shared_ptr<jetswarm::drivers::EmulatedPca9685> pca = std::make_shared<jetswarm::drivers::EmulatedPca9685>();
  std::shared_ptr<jetswarm::drivers::EmulatedIna219> ina = std::make_shared<jetswarm::drivers::EmulatedIna219>();
  /// Every wait the drivers asked for, with the number of transfers made before it.
  std::vector<std::pair<std::chrono::microseconds, std::size_t>> sleeps;

  explicit Rig(std::uint8_t address = 0x60) {
    auto& d = I2cDevices::instance();
    d.reset();
    d.add_bus(1);
    d.attach(1, address, pca);
    d.attach(1, 0x70, pca);
    d.attach(1, 0x41, ina);
  }

  std::unique_ptr<jetswarm::drivers::LinuxI2cBus> open_bus(int retries = 3) {
    auto bus = jetswarm::drivers::LinuxI2cBus::open(1, {retries});
    REQUIRE_MESSAGE(bus.ok(), (bus.ok() ? "" : bus.error().message));
    return std::move(bus).value();
  }

  jetswarm::drivers::Sleeper sleeper() {
    return [this](std::chrono::microseconds d) { sleeps.emplace_back(d, I2cDevices::instance().transfers().size()); };
  }

  I2cDevices& devices() { return I2cDevices::instance(); }
};

/// One LEDn write: the four registers ON_L, ON_H, OFF_L, OFF_H of a channel, as counts (4096 = full bit).
struct ChannelWrite {
  int channel;
  unsigned on;
  unsigned off;
  bool operator==(const ChannelWrite&) const = default;
};

inline std::ostream& operator<<(std::ostream& os, const ChannelWrite& w) {
  return os << "{ch" << w.channel << " on " << w.on << " off " << w.off << "}";
}

/// Groups byte writes to LEDn registers (0x06..0x45) into ChannelWrites; any other write, or a group that
/// is not ON_L, ON_H, OFF_L, OFF_H of one channel in order, fails the test.
inline std::vector<ChannelWrite> channel_writes(const std::vector<RegWrite>& writes) {
  std::vector<ChannelWrite> out;
  REQUIRE(writes.size() % 4 == 0);
  for (std::size_t i = 0; i < writes.size(); i += 4) {
    const int base = writes[i].first;
    REQUIRE(base >= 0x06);
    REQUIRE(base <= 0x42);
    REQUIRE((base - 0x06) % 4 == 0);
    for (int k = 1; k < 4; ++k) REQUIRE(writes[i + static_cast<std::size_t>(k)].first == base + k);
    auto counts = [](std::uint8_t lo, std::uint8_t hi) { return static_cast<unsigned>(lo | (hi << 8)); };
    out.push_back({(base - 0x06) / 4, counts(writes[i].second, writes[i + 1].second),
                   counts(writes[i + 2].second, writes[i + 3].second)});
  }
  return out;
}

/// Readable forms for CHECK(str(actual) == str(expected)).
inline std::string str(const std::vector<ChannelWrite>& ws) {
  std::ostringstream os;
  for (const auto& w : ws) os << w << ' ';
  return os.str();
}
inline std::string str(const std::vector<RegWrite>& ws) {
  std::string s;
  char buf[32];
  for (const auto& w : ws) {
    std::snprintf(buf, sizeof buf, "(0x%02x,0x%02x) ", static_cast<unsigned>(w.first), static_cast<unsigned>(w.second));
    s += buf;
  }
  return s;
}

}  // namespace fake

namespace doctest {
template <>
struct StringMaker<fake::RegWrite> {
  static String convert(const fake::RegWrite& w) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "(0x%02x, 0x%02x)", static_cast<unsigned>(w.first), static_cast<unsigned>(w.second));
    return buf;
  }
};
}  // namespace doctest

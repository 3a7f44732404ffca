// Pca9685 register traffic against the datasheet and the stock JetBot/Adafruit sequence (DESIGN §5).
#include <linux/i2c.h>

#include <cerrno>
#include <chrono>

#include "jetswarm/drivers/pca9685.hpp"
#include "rig.hpp"

using namespace jetswarm::drivers;
using fake::RegWrite;
using std::chrono::microseconds;

TEST_CASE("init writes the stock sequence: all off, MODE2 = OUTDRV, MODE1 = ALLCALL, wait, clear SLEEP, wait") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  REQUIRE(chip.init().ok());
  const std::vector<RegWrite> expected = {
      {0xFA, 0x00}, {0xFB, 0x00}, {0xFC, 0x00}, {0xFD, 0x10},  // ALL_LED full off
      {0x01, 0x04},                                            // MODE2 = OUTDRV
      {0x00, 0x01},                                            // MODE1 = ALLCALL
      {0x00, 0x01},                                            // MODE1 & ~SLEEP (read back 0x01)
  };
  CHECK(fake::str(rig.devices().writes(0x60)) == fake::str(expected));
  // The read of MODE1 sits between the two MODE1 writes; the 5 ms waits after MODE1 = ALLCALL and after wake.
  const auto& t = rig.devices().transfers();
  REQUIRE(t.size() == 8);
  CHECK(t[6].read);
  CHECK(t[6].command == 0x00);
  REQUIRE(rig.sleeps.size() == 2);
  CHECK(rig.sleeps[0] == std::make_pair(microseconds(5000), std::size_t{6}));
  CHECK(rig.sleeps[1] == std::make_pair(microseconds(5000), std::size_t{8}));
  CHECK((rig.pca->reg(0x00) & 0x10) == 0);  // awake
  for (int ch = 0; ch < 16; ++ch) CHECK(rig.pca->duty(ch) == 0.0);
}

TEST_CASE("set_frequency(1600) writes prescale 3 while asleep, then restarts") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  REQUIRE(chip.init().ok());
  rig.devices().clear_transfers();
  rig.sleeps.clear();
  REQUIRE(chip.set_frequency(1600.0).ok());
  const std::vector<RegWrite> expected = {
      {0x00, 0x11},  // (old & 0x7F) | SLEEP
      {0xFE, 0x03},  // PRE_SCALE = round(25e6 / (4096 * 1600)) - 1 = 3
      {0x00, 0x01},  // old
      {0x00, 0x81},  // old | RESTART, after 5 ms
  };
  CHECK(fake::str(rig.devices().writes(0x60)) == fake::str(expected));
  REQUIRE(rig.sleeps.size() == 1);
  CHECK(rig.sleeps[0] == std::make_pair(microseconds(5000), std::size_t{4}));
  CHECK(rig.pca->reg(0xFE) == 3);  // the chip accepted it, so it was asleep
  CHECK(chip.frequency_hz() == doctest::Approx(1525.88).epsilon(1e-4));
}

TEST_CASE("prescale = round(25 MHz / (4096 f)) - 1 within 3..255") {
  CHECK(Pca9685::prescale_for(1600.0) == 3);
  CHECK(Pca9685::prescale_for(1000.0) == 5);  // 6.10 -> 6 - 1
  CHECK(Pca9685::prescale_for(50.0) == 121);  // 122.07 -> 122 - 1
  CHECK(Pca9685::prescale_for(200.0) == 30);  // the power-on 0x1E
  CHECK(Pca9685::prescale_for(5000.0) == 3);
  CHECK(Pca9685::prescale_for(10.0) == 255);
  CHECK(Pca9685::frequency_for(3) == doctest::Approx(1525.88).epsilon(1e-4));
}

TEST_CASE("a frequency the chip cannot make is refused without a write") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  auto r = chip.set_frequency(5000.0);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().code == EINVAL);
  CHECK(r.error().message.find("address 0x60") != std::string::npos);
  CHECK(rig.devices().transfers().empty());
}

TEST_CASE("set_pwm writes ON_L, ON_H, OFF_L, OFF_H of channel n at 0x06 + 4n") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  REQUIRE(chip.set_pwm(8, 0x123, 0x0ABC).ok());
  const std::vector<RegWrite> expected = {{0x26, 0x23}, {0x27, 0x01}, {0x28, 0xBC}, {0x29, 0x0A}};
  CHECK(fake::str(rig.devices().writes(0x60)) == fake::str(expected));
}

TEST_CASE("a pin is high with the full-on bit and low with the full-off bit") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  REQUIRE(chip.set_pin(15, true).ok());
  REQUIRE(chip.set_pin(0, false).ok());
  const std::vector<RegWrite> expected = {{0x42, 0x00}, {0x43, 0x10}, {0x44, 0x00}, {0x45, 0x00},
                                          {0x06, 0x00}, {0x07, 0x00}, {0x08, 0x00}, {0x09, 0x10}};
  CHECK(fake::str(rig.devices().writes(0x60)) == fake::str(expected));
  CHECK(rig.pca->duty(15) == 1.0);
  CHECK(rig.pca->duty(0) == 0.0);
}

TEST_CASE("a duty maps to OFF counts of 4096, with exact 0 full off and exact 1 full on") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  REQUIRE(chip.set_duty(1, 0.5).ok());
  REQUIRE(chip.set_duty(2, 0.0).ok());
  REQUIRE(chip.set_duty(3, 1.0).ok());
  REQUIRE(chip.set_duty(4, 0.0001).ok());  // rounds to 0 counts: full off, never a sliver
  CHECK(fake::str(fake::channel_writes(rig.devices().writes(0x60))) ==
        fake::str({{1, 0, 2048}, {2, 0, 4096}, {3, 4096, 0}, {4, 0, 4096}}));
  CHECK(rig.pca->duty(1) == 0.5);
  CHECK_FALSE(chip.set_duty(1, 1.5).ok());
  CHECK_FALSE(chip.set_duty(1, -0.1).ok());
}

TEST_CASE("a channel outside 0..15 is refused without a write") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  CHECK_FALSE(chip.set_pwm(16, 0, 0).ok());
  CHECK_FALSE(chip.set_pin(-1, true).ok());
  CHECK_FALSE(chip.set_pwm(0, 4097, 0).ok());
  CHECK(rig.devices().transfers().empty());
}

TEST_CASE("all_off turns every channel off through ALL_LED") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  for (int ch = 0; ch < 16; ++ch) REQUIRE(chip.set_pin(ch, true).ok());
  rig.devices().clear_transfers();
  REQUIRE(chip.all_off().ok());
  const std::vector<RegWrite> expected = {{0xFA, 0x00}, {0xFB, 0x00}, {0xFC, 0x00}, {0xFD, 0x10}};
  CHECK(fake::str(rig.devices().writes(0x60)) == fake::str(expected));
  for (int ch = 0; ch < 16; ++ch) CHECK(rig.pca->duty(ch) == 0.0);
}

TEST_CASE("an I2C failure during init is returned with the bus and address") {
  fake::Rig rig;
  auto bus = rig.open_bus(1);
  Pca9685 chip(*bus, 0x60, rig.sleeper());
  rig.devices().fail_next(2, EREMOTEIO);
  auto r = chip.init();
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message.find("i2c bus 1 (/dev/i2c-1), address 0x60") != std::string::npos);
  CHECK(rig.sleeps.empty());
}

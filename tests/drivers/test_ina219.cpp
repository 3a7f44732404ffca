// INA219 battery monitor on the Waveshare JetBot board (DESIGN §5), big-endian registers over SMBus.
#include <linux/i2c.h>

#include "jetswarm/drivers/ina219.hpp"
#include "rig.hpp"

using namespace jetswarm::drivers;

TEST_CASE("init writes calibration 0x1000, then config 0x3EEF, most significant byte first") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  Ina219 ina(*bus);
  REQUIRE(ina.init().ok());
  const auto& t = rig.devices().transfers();
  REQUIRE(t.size() == 2);
  CHECK(t[0].address == 0x41);
  CHECK(t[0].size == I2C_SMBUS_WORD_DATA);
  CHECK(t[0].command == 0x05);
  CHECK(t[0].data == 0x0010);  // on the wire: 0x10, 0x00
  CHECK(t[1].command == 0x00);
  CHECK(t[1].data == 0xEF3E);  // on the wire: 0x3E, 0xEF
  CHECK(rig.ina->reg(0x05) == 0x1000);
  CHECK(rig.ina->reg(0x00) == 0x3EEF);
}

TEST_CASE("bus voltage is (reg 0x02 >> 3) x 4 mV and current reg 0x04 x 0.1 mA") {
  fake::Rig rig;
  rig.ina->set_battery(11.72, 0.352);
  auto bus = rig.open_bus();
  Ina219 ina(*bus);
  REQUIRE(ina.init().ok());
  auto r = ina.read();
  REQUIRE(r.ok());
  CHECK(r.value().bus_voltage_v == doctest::Approx(11.72).epsilon(1e-9));  // 2930 x 4 mV exactly
  CHECK(r.value().current_a == doctest::Approx(0.352).epsilon(1e-9));      // 3520 x 0.1 mA
}

TEST_CASE("a negative current (charging) reads negative") {
  fake::Rig rig;
  rig.ina->set_battery(12.4, -0.5);
  auto bus = rig.open_bus();
  Ina219 ina(*bus);
  REQUIRE(ina.init().ok());
  auto r = ina.read();
  REQUIRE(r.ok());
  CHECK(r.value().current_a == doctest::Approx(-0.5).epsilon(1e-9));
}

TEST_CASE("battery percent is a linear 3S estimate clamped to 0..100") {
  CHECK(battery_percent_3s(12.6) == doctest::Approx(100.0));
  CHECK(battery_percent_3s(10.8) == doctest::Approx(50.0));
  CHECK(battery_percent_3s(8.0) == 0.0);
  CHECK(battery_percent_3s(13.0) == 100.0);
}

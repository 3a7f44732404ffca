#include "jetswarm/drivers/ina219.hpp"

#include <algorithm>

namespace jetswarm::drivers {

using namespace ina219;

Result<> Ina219::init() {
  JETSWARM_TRY(bus_.write_word_data(address_, kCalibration, kCalibrationValue, ByteOrder::msb_first));
  return bus_.write_word_data(address_, kConfig, kConfigValue, ByteOrder::msb_first);
}

Result<BatteryReading> Ina219::read() {
  auto bus_reg = bus_.read_word_data(address_, kBusVoltage, ByteOrder::msb_first);
  if (!bus_reg.ok()) return bus_reg.error();
  auto current_reg = bus_.read_word_data(address_, kCurrent, ByteOrder::msb_first);
  if (!current_reg.ok()) return current_reg.error();
  BatteryReading r;
  r.bus_voltage_v = static_cast<double>(bus_reg.value() >> 3) * kBusVoltageLsbV;
  r.current_a = static_cast<double>(static_cast<std::int16_t>(current_reg.value())) * kCurrentLsbA;
  return r;
}

double battery_percent_3s(double bus_voltage_v) { return std::clamp((bus_voltage_v - 9.0) / 3.6 * 100.0, 0.0, 100.0); }

}  // namespace jetswarm::drivers

// TI INA219 current/power monitor (datasheet SBOS448G), the Waveshare JetBot board's battery monitor.
#pragma once

#include <cstdint>

#include "jetswarm/drivers/i2c_bus.hpp"

namespace jetswarm::drivers {

/// Registers (datasheet 8.6, big-endian 16-bit) and the stock Waveshare settings (DESIGN §5).
namespace ina219 {
constexpr std::uint8_t kConfig = 0x00;
constexpr std::uint8_t kShuntVoltage = 0x01;
constexpr std::uint8_t kBusVoltage = 0x02;  // bits 15..3: voltage in 4 mV; bit 1 CNVR; bit 0 OVF
constexpr std::uint8_t kPower = 0x03;
constexpr std::uint8_t kCurrent = 0x04;  // signed, current LSB 0.1 mA with the calibration below
constexpr std::uint8_t kCalibration = 0x05;

constexpr std::uint16_t kConfigValue = 0x3EEF;       // 32 V range, /8 gain (320 mV), 12-bit x32 averaging, continuous
constexpr std::uint16_t kCalibrationValue = 0x1000;  // 4096: current LSB 0.1 mA with the board's 0.01 ohm shunt
constexpr double kBusVoltageLsbV = 0.004;
constexpr double kCurrentLsbA = 0.0001;
constexpr std::uint8_t kWaveshareAddress = 0x41;
}  // namespace ina219

struct BatteryReading {
  double bus_voltage_v = 0.0;
  double current_a = 0.0;  // positive: drawn from the battery
};

class Ina219 {
 public:
  Ina219(I2cBus& bus, std::uint8_t address = ina219::kWaveshareAddress) : bus_(bus), address_(address) {}

  /// Calibration first (the current register reads 0 until it is set), then the configuration.
  Result<> init();
  Result<BatteryReading> read();

 private:
  I2cBus& bus_;
  std::uint8_t address_;
};

/// A rough state of charge of a 3S Li-ion pack from its voltage (9.0 V empty .. 12.6 V full, linear; the
/// real curve is not linear, so this is for a bench display only). 0..100.
double battery_percent_3s(double bus_voltage_v);

}  // namespace jetswarm::drivers

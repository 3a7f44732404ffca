#include "jetswarm/fw/motor_hardware.hpp"

#include <cerrno>

#include "jetswarm/drivers/ina219.hpp"
#include "jetswarm/drivers/linux_i2c_bus.hpp"
#include "jetswarm/drivers/pca9685.hpp"

namespace jetswarm::fw {

jetswarm::Result<std::unique_ptr<drivers::I2cBus>> open_bus(const BoardConfig& config, bool dry_run,
                                                            const drivers::I2cTraceSink& trace,
                                                            const drivers::EmulatedPca9685** emulated_chip) {
  std::unique_ptr<drivers::I2cBus> bus;
  if (dry_run) {
    auto emulated = std::make_unique<drivers::EmulatedI2cBus>(config.bus);
    if (config.kind != BoardKind::sim) {
      auto chip = std::make_shared<drivers::EmulatedPca9685>();
      emulated->attach(config.resolved_address(), chip);
      emulated->attach(drivers::pca9685::kAllCallAddress, chip);
      if (emulated_chip != nullptr) *emulated_chip = chip.get();
    }
    if (config.kind == BoardKind::waveshare) {
      emulated->attach(drivers::ina219::kWaveshareAddress, std::make_shared<drivers::EmulatedIna219>());
    }
    bus = std::move(emulated);
  } else {
    auto linux_bus = drivers::LinuxI2cBus::open(config.bus, {config.i2c_retries});
    if (!linux_bus.ok()) return linux_bus.error();
    bus = std::move(linux_bus).value();
  }
  if (trace) bus->set_trace(trace);
  return bus;
}

jetswarm::Result<std::unique_ptr<MotorHardware>> MotorHardware::open(const BoardConfig& config,
                                                                     HardwareOptions options) {
  const auto type = hardware_type(config.kind);
  if (!type) {
    return jetswarm::Error{EINVAL,
                           "board type sim has no motor hardware (swarm-fw run publishes its wheel speeds "
                           "instead); use --board or --dry-run to try a real board's writes"};
  }
  std::unique_ptr<MotorHardware> hw(new MotorHardware());
  hw->config_ = config;
  auto bus = open_bus(config, options.dry_run, options.trace, &hw->emulated_);
  if (!bus.ok()) return bus.error();
  hw->bus_ = std::move(bus).value();
  hw->board_ =
      std::make_unique<drivers::MotorBoard>(*hw->bus_, *type, config.resolved_address(), config.motor, options.sleeper);
  hw->drive_ = std::make_unique<drivers::CalibratedMotorBoard>(*hw->board_, config.left, config.right);
  if (options.init) {
    auto r = hw->board_->init(config.pwm_frequency_hz);
    if (!r.ok()) return jetswarm::Error{r.error().code, "PCA9685 init: " + r.error().message};
    hw->stopped_ = true;  // init ends with stop()
  }
  return hw;
}

jetswarm::Result<> MotorHardware::stop() {
  auto r = board_->stop();
  stopped_ = r.ok();
  return r;
}

MotorHardware::~MotorHardware() {
  if (board_ && !stopped_) (void)board_->stop();
}

}  // namespace jetswarm::fw

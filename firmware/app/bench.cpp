#include "jetswarm/fw/bench.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <thread>
#include <vector>

#include "jetswarm/drivers/ina219.hpp"
#include "jetswarm/drivers/linux_i2c_bus.hpp"
#include "jetswarm/drivers/pca9685.hpp"
#include "jetswarm/stop_signal.hpp"

namespace jetswarm::fw {

namespace {

using Clock = std::chrono::steady_clock;

/// Waits `seconds`, polling the stop flag every 20 ms; false when interrupted.
bool wait_or_stop(double seconds) {
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < end) {
    if (stop_requested()) return false;
    std::this_thread::sleep_for(std::min<Clock::duration>(std::chrono::milliseconds(20), end - Clock::now()));
  }
  return !stop_requested();
}

int fail(const std::string& message) {
  std::fprintf(stderr, "swarm-fw: %s\n", message.c_str());
  return kExitFailed;
}

void say_dry_run(const GlobalOptions& o, const BoardConfig& c) {
  if (!o.dry_run) return;
  std::printf("dry run: %s board emulated on i2c-%d at 0x%02x; nothing is written to hardware\n",
              std::string(board_kind_name(c.kind)).c_str(), c.bus, static_cast<unsigned>(c.resolved_address()));
}

/// Opens the motor board; on failure prints the error and returns nullptr.
std::unique_ptr<MotorHardware> open_motors(const GlobalOptions& o, const BoardConfig& c, bool init) {
  say_dry_run(o, c);
  auto options = hardware_options(o);
  options.init = init;
  auto hw = MotorHardware::open(c, options);
  if (!hw.ok()) {
    fail(hw.error().message);
    return nullptr;
  }
  return std::move(hw).value();
}

/// Stops the motors at the end of a command; the result decides the exit status.
int finish(MotorHardware& hw, int status, const char* what) {
  auto r = hw.stop();
  if (!r.ok()) return fail("stopping the motors failed: " + r.error().message);
  if (status == kExitInterrupted) {
    std::printf("interrupted: motors stopped\n");
  } else if (what != nullptr) {
    std::printf("%s\n", what);
  }
  return status;
}

const char* device_hint(int address) {
  switch (address) {
    case 0x3C: return "SSD1306 OLED (waveshare)";
    case 0x40: return "PCA9685 (waveshare-hat) or INA219";
    case 0x41: return "INA219 battery monitor (waveshare)";
    case 0x60: return "PCA9685 motor board (adafruit or waveshare)";
    case 0x70: return "PCA9685 all-call address";
    default: return nullptr;
  }
}

}  // namespace

int i2c_scan(const GlobalOptions& o, std::optional<int> bus_number) {
  BoardConfig c = resolve_board_config(o);
  if (bus_number) c.bus = *bus_number;
  if (o.dry_run)
    std::printf("dry run: emulated i2c-%d with the %s board's chips\n", c.bus,
                std::string(board_kind_name(c.kind)).c_str());
  auto bus = open_bus(c, o.dry_run, {});
  if (!bus.ok()) return fail(bus.error().message);
  std::printf("scanning %s (SMBus receive byte at 0x03..0x77)\n", bus.value()->name().c_str());
  std::printf("     0  1  2  3  4  5  6  7  8  9  a  b  c  d  e  f\n");
  std::vector<int> found;
  for (int row = 0; row < 0x80; row += 16) {
    std::printf("%02x:", row);
    for (int col = 0; col < 16; ++col) {
      const int a = row + col;
      if (a < 0x03 || a > 0x77) {
        std::printf("   ");
        continue;
      }
      auto r = bus.value()->probe(static_cast<std::uint8_t>(a));
      if (!r.ok()) {
        std::printf("\n");
        return fail(r.error().message);
      }
      switch (r.value()) {
        case drivers::ProbeResult::present:
          std::printf(" %02x", a);
          found.push_back(a);
          break;
        case drivers::ProbeResult::busy: std::printf(" UU"); break;
        case drivers::ProbeResult::absent: std::printf(" --"); break;
      }
    }
    std::printf("\n");
  }
  if (found.empty()) {
    std::printf("no device answered on %s: check the wiring and power, or try another --bus\n",
                bus.value()->name().c_str());
    return kExitOk;
  }
  for (int a : found) {
    const char* hint = device_hint(a);
    std::printf("0x%02x%s%s\n", a, hint != nullptr ? "  " : "", hint != nullptr ? hint : "");
  }
  return kExitOk;
}

int motor_set(const GlobalOptions& o, const MotorSetArgs& a) {
  if (!std::isfinite(a.left) || !std::isfinite(a.right)) return fail("--left and --right must be numbers");
  if (!a.mps && (std::abs(a.left) > 1.0 || std::abs(a.right) > 1.0)) {
    std::fprintf(stderr, "swarm-fw: --left and --right are duties in -1..1 (add --mps for m/s)\n");
    return kExitBadInput;
  }
  if (a.mps && (std::abs(a.left) > 2.0 || std::abs(a.right) > 2.0)) {
    std::fprintf(stderr, "swarm-fw: with --mps, --left and --right are wheel speeds in -2..2 m/s\n");
    return kExitBadInput;
  }
  if (!(a.duration_s > 0.0 && a.duration_s <= 3600.0)) {
    std::fprintf(stderr, "swarm-fw: --duration must be in (0, 3600] seconds\n");
    return kExitBadInput;
  }
  const BoardConfig c = resolve_board_config(o);
  auto hw = open_motors(o, c, true);
  if (!hw) return kExitFailed;
  double left = a.left;
  double right = a.right;
  if (a.mps) {
    left = drivers::duty_for_speed(a.left, c.left);
    right = drivers::duty_for_speed(a.right, c.right);
    std::printf("left %+.3f m/s -> duty %+.3f, right %+.3f m/s -> duty %+.3f (calibration from [board.left/right])\n",
                a.left, left, a.right, right);
  }
  std::printf("running: left %+.3f, right %+.3f for %.2f s (Ctrl-C stops)\n", left, right, a.duration_s);
  std::fflush(stdout);
  auto r = hw->board().set_wheels(left, right);
  if (!r.ok()) {
    fail(r.error().message);
    return finish(*hw, kExitFailed, "motors stopped");
  }
  const bool completed = wait_or_stop(a.duration_s);
  return finish(*hw, completed ? kExitOk : kExitInterrupted, "done: motors stopped");
}

StopTargets stop_targets_without_config(const GlobalOptions& o) {
  StopTargets t;
  // The bus: --bus, else the file's [board].bus when that one key reads as a bus number, else bus 1.
  if (o.bus && *o.bus >= 0 && *o.bus <= 255) {
    t.bus = *o.bus;
  } else if (!o.config_path.empty()) {
    try {
      const auto root = ConfigNode::parse_file(o.config_path);
      if (const auto board = root.find_table("board"); board && board->has("bus")) {
        const auto bus = board->integer("bus");
        if (bus >= 0 && bus <= 255) t.bus = static_cast<int>(bus);
      }
    } catch (const ConfigError&) {  // unreadable: the default bus
    }
  }
  // The chips: --address, else the --board's own address, else both JetBot boards' PCA9685s.
  if (o.address && *o.address >= 0x03 && *o.address <= 0x77) {
    t.addresses = {static_cast<std::uint8_t>(*o.address)};
  } else if (const auto kind = parse_board_kind(o.board); kind && hardware_type(*kind)) {
    t.addresses = {drivers::default_address(*hardware_type(*kind))};
  } else {
    t.addresses = {drivers::default_address(drivers::BoardType::adafruit),
                   drivers::default_address(drivers::BoardType::waveshare_hat)};
  }
  return t;
}

int stop_without_config(const GlobalOptions& o, const std::string& problem) {
  const StopTargets t = stop_targets_without_config(o);
  std::unique_ptr<drivers::I2cBus> bus;
  if (o.dry_run) {
    auto emulated = std::make_unique<drivers::EmulatedI2cBus>(t.bus);
    for (auto a : t.addresses) emulated->attach(a, std::make_shared<drivers::EmulatedPca9685>());
    bus = std::move(emulated);
  } else if (auto linux_bus = drivers::LinuxI2cBus::open(t.bus, {}); linux_bus.ok()) {
    bus = std::move(linux_bus).value();
  } else {
    std::fprintf(stderr, "swarm-fw: motor stop: %s\n", linux_bus.error().message.c_str());
  }
  if (bus) {
    if (auto trace = hardware_options(o).trace) bus->set_trace(trace);
    for (auto a : t.addresses) {
      auto r = drivers::Pca9685(*bus, a).all_off();
      if (r.ok()) {
        std::printf("motors stopped (PCA9685 at 0x%02x on %s: every output full off)\n", static_cast<unsigned>(a),
                    bus->name().c_str());
      } else {
        std::fprintf(stderr, "swarm-fw: motor stop at 0x%02x: %s\n", static_cast<unsigned>(a),
                     r.error().message.c_str());
      }
    }
  }
  std::fflush(stdout);
  std::fprintf(stderr, "swarm-fw: %s\n", problem.c_str());
  std::fprintf(stderr,
               "swarm-fw: motor stop used no config: full off written to the board on the command line or the "
               "JetBot boards' addresses; fix the config\n");
  return kExitBadInput;
}

int motor_stop(const GlobalOptions& o) {
  // The stop after a crash and at boot: it must not depend on a valid config (a typo in any table, a
  // missing file). On any config problem it stops without one, then reports the problem.
  BoardConfig c;
  try {
    c = resolve_board_config(o);
  } catch (const ConfigError& e) {
    return stop_without_config(o, e.what());
  } catch (const std::invalid_argument& e) {
    return stop_without_config(o, e.what());
  }
  // No chip init: ALL_LED full off works in any state, and this runs after crashes and at boot.
  auto hw = open_motors(o, c, false);
  if (!hw) return kExitFailed;
  auto r = hw->stop();
  if (!r.ok()) return fail("stopping the motors failed: " + r.error().message);
  std::printf("motors stopped (%s board, %s, 0x%02x)\n", std::string(board_kind_name(c.kind)).c_str(),
              hw->bus().name().c_str(), static_cast<unsigned>(c.resolved_address()));
  return kExitOk;
}

int motor_sweep(const GlobalOptions& o, const SweepArgs& a) {
  if (a.wheel != "left" && a.wheel != "right" && a.wheel != "both") {
    std::fprintf(stderr, "swarm-fw: --wheel must be left, right or both\n");
    return kExitBadInput;
  }
  if (!(a.max_duty > 0.0 && a.max_duty <= 1.0) || a.steps < 1 || a.steps > 100 ||
      !(a.step_s > 0.0 && a.step_s <= 10.0)) {
    std::fprintf(stderr, "swarm-fw: --max must be in (0, 1], --steps in 1..100, --step-duration in (0, 10] s\n");
    return kExitBadInput;
  }
  const BoardConfig c = resolve_board_config(o);
  auto hw = open_motors(o, c, true);
  if (!hw) return kExitFailed;
  std::vector<std::string> wheels;
  if (a.wheel != "right") wheels.emplace_back("left");
  if (a.wheel != "left") wheels.emplace_back("right");
  // Per wheel: 0 -> +max -> 0 -> -max -> 0, one step each step_s. The other wheel stays at zero.
  std::vector<double> ramp;
  for (int i = 1; i <= a.steps; ++i) ramp.push_back(a.max_duty * i / a.steps);
  for (int i = a.steps - 1; i >= -a.steps; --i) ramp.push_back(a.max_duty * i / a.steps);
  for (int i = -a.steps + 1; i <= 0; ++i) ramp.push_back(a.max_duty * i / a.steps);
  const std::size_t total = ramp.size() * wheels.size();
  std::size_t n = 0;
  std::printf(
      "sweep: each wheel 0 -> %+.2f -> 0 -> %+.2f -> 0 in steps of %.2f s; positive should drive the robot "
      "forward (lift it off the floor first)\n",
      a.max_duty, -a.max_duty, a.step_s);
  for (const auto& wheel : wheels) {
    for (double duty : ramp) {
      ++n;
      std::printf("[%3zu/%zu] %-5s %+.2f\n", n, total, wheel.c_str(), duty);
      std::fflush(stdout);
      auto r = wheel == "left" ? hw->board().set_wheels(duty, 0.0) : hw->board().set_wheels(0.0, duty);
      if (!r.ok()) {
        fail(r.error().message);
        return finish(*hw, kExitFailed, "motors stopped");
      }
      if (!wait_or_stop(a.step_s)) return finish(*hw, kExitInterrupted, nullptr);
    }
  }
  return finish(*hw, kExitOk, "sweep done: motors stopped");
}

int battery(const GlobalOptions& o) {
  const BoardConfig c = resolve_board_config(o);
  if (c.kind != BoardKind::waveshare) {
    return fail("the " + std::string(board_kind_name(c.kind)) +
                " board has no battery monitor; only the waveshare board (JetBot AI Kit) has one (INA219 at 0x41)");
  }
  if (o.dry_run) std::printf("dry run: emulated INA219 on i2c-%d at 0x41\n", c.bus);
  auto bus = open_bus(c, o.dry_run, hardware_options(o).trace);
  if (!bus.ok()) return fail(bus.error().message);
  drivers::Ina219 ina(*bus.value());
  auto init = ina.init();
  if (!init.ok()) return fail("INA219: " + init.error().message);
  // One bus + shunt conversion at 12 bits x 32 samples takes 2 x 17 ms (datasheet Table 5).
  std::this_thread::sleep_for(std::chrono::milliseconds(o.dry_run ? 0 : 70));
  auto r = ina.read();
  if (!r.ok()) return fail("INA219: " + r.error().message);
  std::printf("battery: %.2f V, %.3f A (about %.0f %% of a 3S Li-ion pack, estimated from the voltage)\n",
              r.value().bus_voltage_v, r.value().current_a, drivers::battery_percent_3s(r.value().bus_voltage_v));
  return kExitOk;
}

}  // namespace jetswarm::fw

// The bench-test commands of swarm-fw (i2c scan, motor set/stop/sweep, battery). Each returns an exit
// status and prints for a person; motor commands stop the motors at their end and on SIGINT/SIGTERM.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/fw/global_options.hpp"

namespace jetswarm::fw {

struct MotorSetArgs {
  double left = 0.0;  // duty -1..1, or m/s with mps
  double right = 0.0;
  double duration_s = 2.0;
  bool mps = false;
};

struct SweepArgs {
  std::string wheel = "both";  // left, right or both (one after the other)
  double max_duty = 0.5;
  int steps = 5;  // per quarter ramp (0 -> max)
  double step_s = 0.3;
};

int i2c_scan(const GlobalOptions& options, std::optional<int> bus);
int motor_set(const GlobalOptions& options, const MotorSetArgs& args);
/// ALL_LED full off. On any config problem (TOML error, unknown key, missing file, bad --board) it still
/// writes full off, to stop_targets_without_config, then reports the problem and returns kExitBadInput.
int motor_stop(const GlobalOptions& options);

/// Where motor stop writes when the config cannot be used: bus --bus, else the file's [board].bus if that
/// key alone reads, else 1; address --address, else --board's own, else 0x60 and 0x40 (both JetBot boards).
struct StopTargets {
  int bus = 1;
  std::vector<std::uint8_t> addresses;
};
StopTargets stop_targets_without_config(const GlobalOptions& options);
int motor_sweep(const GlobalOptions& options, const SweepArgs& args);
int battery(const GlobalOptions& options);

}  // namespace jetswarm::fw

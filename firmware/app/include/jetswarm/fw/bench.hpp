// The bench-test commands of swarm-fw (i2c scan, motor set/stop/sweep, battery). Each returns an exit
// status and prints for a person; motor commands stop the motors at their end and on SIGINT/SIGTERM.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/fw/motor_hardware.hpp"
#include "jetswarm/fw/robot_config.hpp"

namespace jetswarm::fw {

/// The options every subcommand shares (set on the top-level command line).
struct GlobalOptions {
  std::string config_path;     // robot config (TOML); empty: defaults (adafruit on bus 1)
  std::string board;           // overrides [board].type
  std::optional<int> bus;      // overrides [board].bus
  std::optional<int> address;  // overrides [board].address
  bool i2c_trace = false;
  bool dry_run = false;
  std::string log_level = "warn";
};

// Exit statuses: jetswarm/exit_code.hpp (kExitOk, kExitFailed, kExitBadInput, kExitInterrupted), the same
// for every binary.

/// The config file's [board] with the command-line overrides applied. Throws ConfigError for a bad file
/// and std::invalid_argument for a bad override.
BoardConfig resolve_board_config(const GlobalOptions& options);

/// Hardware options for the global options: dry run, and a stdout trace sink for --i2c-trace.
HardwareOptions hardware_options(const GlobalOptions& options);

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

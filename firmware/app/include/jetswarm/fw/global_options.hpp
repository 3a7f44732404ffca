// The options every swarm-fw subcommand shares (set on the top-level command line), and the board they select.
#pragma once

#include <optional>
#include <string>

#include "jetswarm/fw/motor_hardware.hpp"
#include "jetswarm/fw/robot_config.hpp"

namespace jetswarm::fw {

struct GlobalOptions {
  std::string config_path;     // robot config (TOML); empty: defaults (adafruit on bus 1)
  std::string board;           // overrides [board].type
  std::optional<int> bus;      // overrides [board].bus
  std::optional<int> address;  // overrides [board].address
  bool i2c_trace = false;
  bool dry_run = false;
  std::string log_level = "warn";
};

/// The config file's [board] with the command-line overrides applied. Throws ConfigError for a bad file
/// and std::invalid_argument for a bad override.
BoardConfig resolve_board_config(const GlobalOptions& options);

/// Hardware options for the global options: dry run, and a stdout trace sink for --i2c-trace.
HardwareOptions hardware_options(const GlobalOptions& options);

}  // namespace jetswarm::fw

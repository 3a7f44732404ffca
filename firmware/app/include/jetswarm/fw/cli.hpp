// swarm-fw's command line: each subcommand is registered by one add_*_command function, so main.cpp is a
// list of them (run by jetswarm::run_command_line). A subcommand stores its action in the context;
// run_action runs it after parsing.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

#include "jetswarm/fw/global_options.hpp"

namespace jetswarm::fw {

struct CliContext {
  GlobalOptions global;
  /// Set by the chosen subcommand's callback; returns the exit status.
  std::function<int()> action;
};

/// "swarm-fw 0.1.0 (aarch64, g++ 12.2.0)": the version and the target architecture of this build.
std::string version_string();

/// --config, --board, --bus, --address, --i2c-trace, --dry-run, --log-level, --version, and exactly one
/// subcommand required. Call first: it also makes subcommands accept these options after their own
/// (fallthrough).
void add_global_options(CLI::App& app, CliContext& context);
void add_i2c_command(CLI::App& app, CliContext& context);
void add_motor_command(CLI::App& app, CliContext& context);
void add_battery_command(CLI::App& app, CliContext& context);

/// A check for every floating-point option: CLI11 reads "nan" and "inf" as numbers; this refuses them.
CLI::Validator finite_number();

/// Runs the action as jetswarm::run_command does: logging and the SIGINT/SIGTERM handlers set up, config
/// and argument errors a message and exit status 2.
int run_action(CliContext& context);

}  // namespace jetswarm::fw

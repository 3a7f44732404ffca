// swarm-sim's command line: each subcommand is registered by one add_*_command function, so main.cpp is a
// list of them. A subcommand stores its action in the context; run_action runs it after parsing.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

struct CliContext {
  std::string log_level = "info";
  /// Set by the chosen subcommand's callback; returns the exit status.
  std::function<int()> action;
};

/// `world`'s overrides of the scenario's camera; unset ones keep the scenario's value.
struct CameraOverrides {
  std::optional<double> latency_s;
  std::optional<double> drop_probability;
  std::optional<double> jitter_s;
};

void apply_camera_overrides(Scenario& scenario, const CameraOverrides& overrides);

/// --log-level, and exactly one subcommand required.
void add_global_options(CLI::App& app, CliContext& context);
void add_run_command(CLI::App& app, CliContext& context);
void add_check_command(CLI::App& app, CliContext& context);
void add_world_command(CLI::App& app, CliContext& context);
void add_report_command(CLI::App& app, CliContext& context);
void add_lockstep_command(CLI::App& app, CliContext& context);

/// Sets up logging and runs the action; a bad --log-level or a scenario's ConfigError is a message and
/// exit status 2 (kExitBadInput).
int run_action(CliContext& context);

}  // namespace jetswarm::sim

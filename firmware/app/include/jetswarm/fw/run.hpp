// `swarm-fw run`: the robot's control loop over the bus (docs/HARDWARE.md, docs/ARCHITECTURE.md).
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/fw/cli.hpp"
#include "jetswarm/fw/run_config.hpp"

namespace jetswarm::fw {

/// The loop: subscribe, step at control_rate_hz and at every new pose, drive the wheels, publish the state,
/// until SIGINT/SIGTERM (or `max_duration_s`). Every way out stops the motors. Returns an exit status.
/// `on_tick` runs once per control step (the supervisor's heartbeat).
int run_robot(const RunConfig& config, const GlobalOptions& global, std::optional<double> max_duration_s = {},
              const std::function<void()>& on_tick = {});

void add_run_command(CLI::App& app, CliContext& context);
/// `swarm-fw config-reference`: docs/CONFIG.md on stdout.
void add_config_reference_command(CLI::App& app, CliContext& context);

}  // namespace jetswarm::fw

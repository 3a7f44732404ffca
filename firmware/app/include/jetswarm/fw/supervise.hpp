// `swarm-fw run --supervise`: the parent process that stops the motors when the control loop cannot
// (docs/SAFETY.md, "When swarm-fw itself fails").
#pragma once

#include <optional>

#include "jetswarm/fw/global_options.hpp"
#include "jetswarm/fw/run_config.hpp"

namespace jetswarm::fw {

/// Forks; the child runs run_robot, this process holds a stop path of its own (the board, ALL_LED full off;
/// or zero wheels on the bus for the sim board) and writes it the moment the child's loop has been silent
/// for watchdog_s (SIGSTOP, a stuck thread: the child is killed first) or the child dies. It alone talks to
/// systemd (READY=1, WATCHDOG=1 while the loop ticks). Returns the child's exit status, or kExitFailed after
/// a stall.
int supervise_robot(const RunConfig& config, const GlobalOptions& global, std::optional<double> max_duration_s = {});

}  // namespace jetswarm::fw

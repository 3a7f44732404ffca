// swarm-sim: runs jetswarm's control code on simulated robots. Subcommands: run, check, world, report, lockstep.
// Each is registered by one add_*_command call; the work is in jetswarm_sim_world (sim/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/sim/cli.hpp"

int main(int argc, char** argv) {
  namespace sim = jetswarm::sim;
  CLI::App app{R"(swarm-sim: runs jetswarm's own control code on simulated robots and writes a report.
Example: swarm-sim run scenarios/paper_d_swarm_obstacle.toml --out out/d)"};
  sim::CliContext context;
  return jetswarm::run_command_line(argc, argv, app, context,
                                    {sim::add_global_options, sim::add_run_command, sim::add_check_command,
                                     sim::add_world_command, sim::add_report_command, sim::add_lockstep_command},
                                    sim::run_action);
}

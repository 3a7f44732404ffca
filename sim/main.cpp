// swarm-sim: runs jetswarm's control code on simulated robots. Subcommands: run, check, world, report.
// Each is registered by one add_*_command call; the work is in jetswarm_sim_world (sim/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/sim/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-sim: runs jetswarm's own control code on simulated robots and writes a report.\n"
      "Example: swarm-sim run scenarios/paper_d_swarm_obstacle.toml --out out/d"};
  jetswarm::sim::CliContext context;
  jetswarm::sim::add_global_options(app, context);
  jetswarm::sim::add_run_command(app, context);
  jetswarm::sim::add_check_command(app, context);
  jetswarm::sim::add_world_command(app, context);
  jetswarm::sim::add_report_command(app, context);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  return jetswarm::sim::run_action(context);
}

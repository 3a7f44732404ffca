// swarm-fw: the on-robot firmware. Subcommands: the bench-test tools (i2c, motor, battery) and the
// control loop (run). Each is registered by one add_*_command call; the work is in jetswarm_fw_cli.
#include <CLI/CLI.hpp>

#include "jetswarm/fw/calibrate.hpp"
#include "jetswarm/fw/cli.hpp"
#include "jetswarm/fw/run.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-fw: jetswarm's firmware for one robot: bench tests of its motor board and (swarm-fw run) the control "
      "loop.\n"
      "Bench test a new robot (docs/HARDWARE.md):\n"
      "  swarm-fw i2c scan                          which addresses answer on /dev/i2c-1\n"
      "  swarm-fw motor sweep                       ramp each wheel, wheels off the floor\n"
      "  swarm-fw motor set --left 0.3 --right 0.3  both wheels forward at 30 % for 2 s\n"
      "  swarm-fw --dry-run --i2c-trace motor set -l 0.5 -r 0.5 -d 0.1   what would be written, no hardware"};
  jetswarm::fw::CliContext context;
  jetswarm::fw::add_global_options(app, context);
  jetswarm::fw::add_i2c_command(app, context);
  jetswarm::fw::add_motor_command(app, context);
  jetswarm::fw::add_battery_command(app, context);
  jetswarm::fw::add_run_command(app, context);
  jetswarm::fw::add_calibrate_command(app, context);
  jetswarm::fw::add_config_reference_command(app, context);
  return jetswarm::fw::parse_and_run(app, context, argc, argv);
}

// swarm-fw: the on-robot firmware. Subcommands: the bench-test tools (i2c, motor, battery) and the
// control loop (run). Each is registered by one add_*_command call; the work is in jetswarm_fw_cli.
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/fw/calibrate.hpp"
#include "jetswarm/fw/cli.hpp"
#include "jetswarm/fw/run.hpp"

int main(int argc, char** argv) {
  namespace fw = jetswarm::fw;
  CLI::App app{
      R"(swarm-fw: jetswarm's firmware for one robot: bench tests of its motor board and (swarm-fw run) the control loop.
Bench test a new robot (docs/HARDWARE.md):
  swarm-fw i2c scan                          which addresses answer on /dev/i2c-1
  swarm-fw motor sweep                       ramp each wheel, wheels off the floor
  swarm-fw motor set --left 0.3 --right 0.3  both wheels forward at 30 % for 2 s
  swarm-fw --dry-run --i2c-trace motor set -l 0.5 -r 0.5 -d 0.1   what would be written, no hardware)"};
  fw::CliContext context;
  return jetswarm::run_command_line(
      argc, argv, app, context,
      {fw::add_global_options, fw::add_i2c_command, fw::add_motor_command, fw::add_battery_command, fw::add_run_command,
       fw::add_calibrate_command, fw::add_config_reference_command},
      fw::run_action);
}

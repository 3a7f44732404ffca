// swarmctl's command line: its options and subcommands, and running the one that was given.
// main() is jetswarm::run_command_line with define_command_line and run.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/swarmctl/commands.hpp"

namespace jetswarm::swarmctl {

/// What the command line asked for; filled by the parse of the app define_command_line() made.
struct Invocation {
  Options options;
  std::string log_level = "warn";
  FormationArgs formation;
  GoalArgs goal;
  DriveArgs drive;
  std::vector<std::string> path_points;
  double path_speed_mps = 0.12;
  std::vector<std::string> param_pairs;
  std::string path_group;    // path --group
  std::string params_group;  // params --group
  std::optional<double> watch_duration_s;
  int wait_robot = 1;
  std::string wait_mode = "goal_reached";
  std::function<int()> command;  // the subcommand given, set when it is parsed
};

/// The app's description: what swarmctl does, with examples.
extern const char* const kDescription;

/// Adds swarmctl's options and subcommands to `app` (exactly one subcommand required), parsed into
/// `invocation`, which must outlive the app.
void define_command_line(CLI::App& app, Invocation& invocation);

/// Runs the command as jetswarm::run_command does: logging and the stop signal set up; its exit status
/// (kExitBadInput for an unknown log level or a bad scenario file, kExitFailed for any other error).
int run(const Invocation& invocation);

}  // namespace jetswarm::swarmctl

// How every binary ends on a command-line problem: --help and --version exit 0; any other parse error
// (unknown option, missing or malformed value, NaN refused by a check) prints CLI11's message and exits
// kExitBadInput (2), never CLI11's own codes (100 and up).
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <initializer_list>
#include <optional>
#include <string>
#include <type_traits>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/version.hpp"

namespace jetswarm {

/// Parses argv into app. Returns the exit status when the program must end now (help, version, bad
/// input), nothing when it should go on: `if (const auto done = parse_command_line(app, argc, argv)) return *done;`
[[nodiscard]] inline std::optional<int> parse_command_line(CLI::App& app, int argc, const char* const* argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }
  return std::nullopt;
}

/// A number option's check that CLI11's own lack: NaN passes every comparison PositiveNumber and Range make
/// (`--duration nan` ran until killed). Refuses NaN, the infinities and values outside [min, max].
inline CLI::Validator finite_in(double min, double max) {
  char range[64];
  std::snprintf(range, sizeof range, "[%g, %g]", min, max);
  return CLI::Validator(
      [min, max, in = std::string(range)](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str()) return {};  // not a number at all: CLI11's conversion says so
        if (!std::isfinite(v)) return "must be a finite number, got " + text;
        if (v < min || v > max) return "must be in " + in + ", got " + text;
        return {};
      },
      "FINITE in " + std::string(range));
}

/// One part of a binary's command line: adds options or a subcommand to app, parsed into context.
template <class Context>
using CommandLinePart = void (*)(CLI::App& app, Context& context);

/// "NAME VERSION" for --version, NAME the program's file name (argv[0] without its folder).
inline std::string version_line(const char* argv0) {
  const std::string path = argv0 != nullptr ? argv0 : "jetswarm";
  return path.substr(path.find_last_of('/') + 1) + " " + kVersion;
}

/// A binary's whole command line, so that its main is a list of parts: adds each part to app in order (and
/// --version, unless a part set its own), parses argv (see parse_command_line), and unless that ends the
/// program returns run(context).
template <class Context, class Run>
int run_command_line(int argc, const char* const* argv, CLI::App& app, Context& context,
                     std::initializer_list<std::type_identity_t<CommandLinePart<Context>>> parts, Run run) {
  for (const auto add : parts) add(app, context);
  if (app.get_version_ptr() == nullptr && argc > 0) app.set_version_flag("--version", version_line(argv[0]));
  if (const auto done = parse_command_line(app, argc, argv)) return *done;
  return run(context);
}

/// The same for a context whose chosen command leaves its work in context.action (returning the exit status).
template <class Context>
int run_command_line(int argc, const char* const* argv, CLI::App& app, Context& context,
                     std::initializer_list<std::type_identity_t<CommandLinePart<Context>>> parts) {
  return run_command_line(argc, argv, app, context, parts, [](Context& c) { return c.action(); });
}

/// How a binary runs the command its command line chose: sets up logging as program at log_level, installs
/// the stop-signal handlers and returns command's status. A bad log level, no command, or a ConfigError or
/// std::invalid_argument out of it is a message "program: ..." and kExitBadInput; any other std::exception
/// is a message and kExitFailed.
int run_command(const std::string& program, const std::string& log_level, const std::function<int()>& command);

}  // namespace jetswarm

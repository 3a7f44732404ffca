// How every binary ends on a command-line problem: --help and --version exit 0; any other parse error
// (unknown option, missing or malformed value, NaN refused by a check) prints CLI11's message and exits
// kExitBadInput (2), never CLI11's own codes (100 and up).
#pragma once

#include <CLI/CLI.hpp>
#include <optional>

#include "jetswarm/exit_code.hpp"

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

}  // namespace jetswarm

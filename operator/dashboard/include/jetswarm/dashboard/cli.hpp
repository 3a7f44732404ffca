// swarm-dashboard's command line: the options, their checks into ServerOptions, and serving until a signal.
// main.cpp registers them and runs the context's action.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <string>

#include "jetswarm/dashboard/listen.hpp"
#include "jetswarm/dashboard/server.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::dashboard {

/// The command line as given, before server_options checks it.
struct CliArgs {
  ServerOptions server;
  std::string listen = "127.0.0.1:8080";
  std::string token_file;
  std::string token;
  bool token_given = false;  // --token, even an empty one
  bool no_token = false;
  std::string log_level = "info";
};

/// The server's options: --listen split into host and port, the token read from --token-file or checked
/// from --token, the live view's offset d also the command limits'. The error is the message to exit 2 with.
jetswarm::Result<ServerOptions> server_options(CliArgs args);

struct CliContext {
  CliArgs args;
  /// Checks the options and serves until SIGINT/SIGTERM; returns the exit status.
  std::function<int()> action;
};

/// Every option of swarm-dashboard; sets the action.
void add_dashboard_options(CLI::App& app, CliContext& context);

}  // namespace jetswarm::dashboard

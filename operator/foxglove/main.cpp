// swarm-foxglove: the swarm live in Foxglove. The options, their checks and the serving are in
// jetswarm_foxglove_cli (src/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/foxglove_live/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{R"(swarm-foxglove: the swarm live in Foxglove (its WebSocket protocol, foxglove.websocket.v1).
It reads every topic of the bus through swarm-broker and serves the channels swarm-record writes for
Foxglove (the scene, the frames, the plots), at most --max-hz each. Read-only: it sends nothing.
Example:
  swarm-foxglove --no-token                           (then in Foxglove: Open connection, ws://127.0.0.1:8765)
  swarm-foxglove --token-file T --listen 0.0.0.0:8765 (the lab network: ws://HOST:8765/?token=...))"};
  jetswarm::foxglove_live::CliContext context;
  return jetswarm::run_command_line(argc, argv, app, context, {jetswarm::foxglove_live::add_foxglove_options});
}

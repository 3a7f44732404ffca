// swarm-dashboard: the operator's web page. The options, their checks and the serving are in
// jetswarm_dashboard_cli (src/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/dashboard/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{R"(swarm-dashboard: the operator's web page for the swarm, served from the camera PC.
It reads the bus through swarm-broker and sends the operator's commands, repeated until every robot
confirms them. Every command except the e-stop needs the access token.
Example:
  head -c 24 /dev/urandom | base64 > ~/.jetswarm-token && chmod 600 ~/.jetswarm-token
  swarm-dashboard --token-file ~/.jetswarm-token           (then open http://127.0.0.1:8080/)
  swarm-dashboard --token-file T --listen 0.0.0.0:8080     (the lab network: read docs/DASHBOARD.md))"};
  jetswarm::dashboard::CliContext context;
  return jetswarm::run_command_line(argc, argv, app, context, {jetswarm::dashboard::add_dashboard_options});
}

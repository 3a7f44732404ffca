// swarm-broker: routes every jetswarm topic between publishers and subscribers (see --help). The options
// and `keygen` are in jetswarm_broker_cli (broker/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/broker/cli.hpp"
#include "jetswarm/command_line.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-broker: the jetswarm message broker.\n"
      "Publishers (swarm-vision, swarm-sim, swarm-fw, swarmctl) connect to the frontend; subscribers\n"
      "connect to the backend. Topics are routed by prefix without decoding. The latest cmd/* and\n"
      "obstacles messages are cached and replayed to every new subscriber (and kept in --state across\n"
      "restarts); cmd/estop is always served ENGAGED after start until an operator resumes.\n"
      "Per-topic counts are published on stats/broker once a second. Protocol: docs/PROTOCOL.md.\n"
      "Examples:\n"
      "  swarm-broker                                   # tcp://*:5555 (frontend) and tcp://*:5556 (backend)\n"
      "  swarm-broker --state /var/lib/jetswarm/broker.state\n"
      "  swarm-broker keygen --out broker               # writes broker.pub and broker.key\n"
      "  swarm-broker --curve-secret broker.key --allowed-clients clients.txt"};
  jetswarm::broker::CliContext context;
  jetswarm::broker::add_broker_options(app, context);
  jetswarm::broker::add_keygen_command(app, context);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  return context.action();
}

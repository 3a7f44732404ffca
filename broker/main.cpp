// swarm-broker: routes every jetswarm topic between publishers and subscribers (see --help). The options
// and `keygen` are in jetswarm_broker_cli (broker/cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/broker/cli.hpp"
#include "jetswarm/command_line.hpp"

int main(int argc, char** argv) {
  CLI::App app{R"(swarm-broker: the jetswarm message broker.
Publishers (swarm-vision, swarm-sim, swarm-fw, swarmctl) connect to the frontend; subscribers
connect to the backend. Topics are routed by prefix without decoding. The latest obstacles and
cmd/* messages (of the group commands: the latest of each group) are cached and replayed to every
new subscriber in the order they arrived (and kept in --state across restarts); cmd/estop is always served ENGAGED after start until an operator resumes.
Per-topic counts are published on stats/broker once a second. Protocol: docs/PROTOCOL.md.
Examples:
  swarm-broker                                   # tcp://*:5555 (frontend) and tcp://*:5556 (backend)
  swarm-broker --state /var/lib/jetswarm/broker.state
  swarm-broker keygen --out broker               # writes broker.pub and broker.key
  swarm-broker --curve-secret broker.key --allowed-clients clients.txt)"};
  jetswarm::broker::CliContext context;
  return jetswarm::run_command_line(argc, argv, app, context,
                                    {jetswarm::broker::add_broker_options, jetswarm::broker::add_keygen_command});
}

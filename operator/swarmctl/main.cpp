// swarmctl: the operator's command line (operator/swarmctl/src: its commands, each tested in
// tests/swarmctl as the process the operator runs).
#include "jetswarm/command_line.hpp"
#include "jetswarm/swarmctl/command_line.hpp"

int main(int argc, char** argv) {
  jetswarm::swarmctl::Invocation invocation;
  CLI::App app{jetswarm::swarmctl::kDescription};
  jetswarm::swarmctl::define_command_line(app, invocation);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  return jetswarm::swarmctl::run(invocation);
}

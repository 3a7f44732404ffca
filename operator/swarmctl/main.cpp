// swarmctl: the operator's command line (operator/swarmctl/src: its commands, each tested in
// tests/swarmctl as the process the operator runs).
#include "jetswarm/command_line.hpp"
#include "jetswarm/swarmctl/command_line.hpp"

int main(int argc, char** argv) {
  CLI::App app{jetswarm::swarmctl::kDescription};
  jetswarm::swarmctl::Invocation invocation;
  return jetswarm::run_command_line(argc, argv, app, invocation, {jetswarm::swarmctl::define_command_line},
                                    jetswarm::swarmctl::run);
}

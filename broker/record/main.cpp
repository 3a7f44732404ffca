// swarm-record: writes everything that crosses the jetswarm bus to an MCAP file (see --help). The options
// and the recording are in jetswarm_record_cli (cli.cpp).
#include <CLI/CLI.hpp>

#include "jetswarm/command_line.hpp"
#include "jetswarm/record/cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{R"(swarm-record: records everything that crosses the jetswarm bus into an MCAP file
(https://mcap.dev; opens in Foxglove, `mcap` CLI, @mcap/core, and swarm-sim report).
It subscribes to swarm-broker's backend like any other client and writes each message with
its FlatBuffers schema (jetswarm.fbs, embedded in the file) so that other tools can decode it.
Log times are this machine's wall clock at receipt. Data goes to disk in chunks of about
--chunk-kib or 1 s, so a recorder that is killed or crashes loses at most the last second;
Ctrl-C or SIGTERM finishes the file (summary and index) and exits 0. Protocol: docs/PROTOCOL.md.
Examples:
  swarm-record --out run.mcap                              # everything, until Ctrl-C
  swarm-record --backend tcp://10.0.0.2:5556 --out run.mcap --duration 60
  swarm-record --out poses.mcap --topics poses state/      # only these topic prefixes)"};
  jetswarm::record::CliContext context;
  return jetswarm::run_command_line(argc, argv, app, context, {jetswarm::record::add_record_options});
}

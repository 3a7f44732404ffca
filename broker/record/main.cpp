// swarm-record: writes everything that crosses the jetswarm bus to an MCAP file (see --help).
#include <CLI/CLI.hpp>
#include <iostream>

#include "jetswarm/command_line.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/record/recorder.hpp"
#include "jetswarm/stop_signal.hpp"

int main(int argc, char** argv) {
  jetswarm::record::RecordOptions options;
  options.backend = "tcp://127.0.0.1:5556";
  double duration_s = 0;
  std::size_t chunk_kib = options.writer.chunk_size_bytes / 1024;
  bool sync = false;

  CLI::App app{
      "swarm-record: records everything that crosses the jetswarm bus into an MCAP file\n"
      "(https://mcap.dev; opens in Foxglove, `mcap` CLI, @mcap/core, and swarm-sim report).\n"
      "It subscribes to swarm-broker's backend like any other client and writes each message with\n"
      "its FlatBuffers schema (jetswarm.fbs, embedded in the file) so that other tools can decode it.\n"
      "Log times are this machine's wall clock at receipt. Data goes to disk in chunks of about\n"
      "--chunk-kib or 1 s, so a recorder that is killed or crashes loses at most the last second;\n"
      "Ctrl-C or SIGTERM finishes the file (summary and index) and exits 0. Protocol: docs/PROTOCOL.md.\n"
      "Examples:\n"
      "  swarm-record --out run.mcap                              # everything, until Ctrl-C\n"
      "  swarm-record --backend tcp://10.0.0.2:5556 --out run.mcap --duration 60\n"
      "  swarm-record --out poses.mcap --topics poses state/      # only these topic prefixes"};
  app.add_option("--backend", options.backend, "swarm-broker's backend endpoint (subscriber side)")
      ->capture_default_str();
  app.add_option("--out", options.out, "MCAP file to write (replaced if it exists)")->required();
  app.add_option("--duration", duration_s, "stop by itself after this many seconds (default: until a signal)")
      ->check(CLI::PositiveNumber);
  app.add_option("--topics", options.topics,
                 "record only topics starting with these prefixes, e.g. poses state/1/ cmd/ (default: all)");
  app.add_option("--progress", options.progress_interval_s, "seconds between progress lines (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--chunk-kib", chunk_kib, "write a chunk to disk when it reaches this size (KiB)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20));
  app.add_flag("--sync", sync, "fdatasync after every chunk (survives a power cut; slower on SD cards)");
  app.set_version_flag("--version", "swarm-record " JETSWARM_VERSION);
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;

  jetswarm::setup_logging("swarm-record", "warn");
  if (duration_s > 0) options.duration_s = duration_s;
  options.writer.chunk_size_bytes = chunk_kib * 1024;
  options.writer.sync_each_chunk = sync;
  options.writer.library = "jetswarm swarm-record " JETSWARM_VERSION;

  jetswarm::install_stop_signal_handlers();

  const auto result = jetswarm::record::run_recording(options, jetswarm::stop_flag(), [](const std::string& line) {
    std::cout << "swarm-record: " << line << std::endl;
  });
  if (!result) {
    std::cerr << "swarm-record: " << result.error() << "\n";
    return 1;
  }
  return 0;
}

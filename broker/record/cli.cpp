#include "jetswarm/record/cli.hpp"

#include <iostream>

#include "jetswarm/command_line.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/version.hpp"

namespace jetswarm::record {

RecordOptions record_options(const CliArgs& args) {
  RecordOptions options = args.options;
  if (args.duration_s > 0) options.duration_s = args.duration_s;
  options.writer.chunk_size_bytes = args.chunk_kib * 1024;
  options.writer.sync_each_chunk = args.sync;
  options.writer.library = std::string("jetswarm swarm-record ") + kVersion;
  return options;
}

void add_record_options(CLI::App& app, CliContext& ctx) {
  auto& a = ctx.args;
  a.options.backend = "tcp://127.0.0.1:5556";
  app.add_option("--backend", a.options.backend,
                 "swarm-broker's backend endpoint (subscriber side); several brokers: a comma-separated list")
      ->capture_default_str();
  app.add_option("--out", a.options.out, "MCAP file to write (replaced if it exists)")->required();
  // nan passed PositiveNumber and then meant "no duration" (recorded until killed); above 1e7 s (116 days) is a
  // typo, and near 9e9 s the steady clock's nanoseconds overflow.
  app.add_option("--duration", a.duration_s, "stop by itself after this many seconds (default: until a signal)")
      ->check(CLI::PositiveNumber)
      ->check(finite_in(0.0, 1e7));
  app.add_option("--topics", a.options.topics,
                 "record only topics starting with these prefixes, e.g. poses state/1/ cmd/ (default: all)");
  app.add_option("--progress", a.options.progress_interval_s, "seconds between progress lines (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--chunk-kib", a.chunk_kib, "write a chunk to disk when it reaches this size (KiB)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20));
  app.add_flag_callback(
      "--no-foxglove", [&a] { a.options.foxglove = false; },
      "record the raw topics only, without the Foxglove channels (/jetswarm/scene, /tf, ...: docs/FOXGLOVE.md)");
  app.add_flag("--sync", a.sync, "fdatasync after every chunk (survives a power cut; slower on SD cards)");
  ctx.action = [&ctx] {
    setup_logging("swarm-record", "warn");
    install_stop_signal_handlers();
    const auto result = run_recording(record_options(ctx.args), stop_flag(), [](const std::string& line) {
      std::cout << "swarm-record: " << line << std::endl;
    });
    if (!result) {
      std::cerr << "swarm-record: " << result.error().message << "\n";
      return kExitFailed;
    }
    return kExitOk;
  };
}

}  // namespace jetswarm::record

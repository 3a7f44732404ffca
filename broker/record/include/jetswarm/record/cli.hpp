// swarm-record's command line: the options into RecordOptions, and the recording until a signal. main.cpp
// registers them and runs the context's action.
#pragma once

#include <CLI/CLI.hpp>
#include <cstddef>
#include <functional>

#include "jetswarm/record/recorder.hpp"

namespace jetswarm::record {

/// The command line as given, before record_options turns it into RecordOptions.
struct CliArgs {
  RecordOptions options;
  double duration_s = 0;  // 0: until a signal
  std::size_t chunk_kib = mcap::WriterOptions{}.chunk_size_bytes / 1024;
  bool sync = false;
};

/// What run_recording takes: the duration (none for 0), the chunk size in bytes, fdatasync per chunk, and
/// this program's name and version as the file's library.
RecordOptions record_options(const CliArgs& args);

struct CliContext {
  CliArgs args;
  /// Records until a signal or --duration; returns the exit status.
  std::function<int()> action;
};

/// Every option of swarm-record (and --version); sets the action.
void add_record_options(CLI::App& app, CliContext& context);

}  // namespace jetswarm::record

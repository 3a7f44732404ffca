// swarm-record's logic: what crosses the jetswarm bus, as MCAP channels with FlatBuffers schemas.
// Recorder maps topics to channels and schemas (one per root table, the embedded .bfbs as data);
// run_recording() is the receive loop swarm-record runs.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/mcap/writer.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::record {

/// jetswarm.fbs as a binary schema (flatc --schema -b --bfbs-comments), embedded at build time.
std::span<const std::uint8_t> binary_schema();

/// The fully qualified FlatBuffers root table of a topic in docs/PROTOCOL.md, e.g.
/// "jetswarm.wire.Poses" for "poses", "jetswarm.wire.State" for "state/3/"; empty for any other.
std::string_view schema_name_for(std::string_view topic);

/// Records [topic, payload] pairs into a Writer. Known topics get a `flatbuffer` channel whose
/// schema is their root table (created on first sight, shared by every topic of that table);
/// topics not in docs/PROTOCOL.md are recorded too, on a channel with no schema (id 0) and
/// message encoding "", because the broker forwards them and a newer client may be behind them.
class Recorder {
 public:
  explicit Recorder(mcap::Writer& writer) : writer_(writer) {}

  /// Called once per new channel: its topic and schema name (empty for an unknown topic).
  std::function<void(std::string_view topic, std::string_view schema)> on_new_channel;

  /// Writes one message; log and publish time are both `receive_time_ns` (the recorder's
  /// CLOCK_REALTIME at receipt: payload stamps are monotonic seconds of another host).
  jetswarm::Result<> record(std::string_view topic, mcap::Bytes payload, std::uint64_t receive_time_ns);

  std::size_t channels() const { return channels_.size(); }

 private:
  mcap::Writer& writer_;
  std::map<std::string, std::uint16_t, std::less<>> channels_;
  std::map<std::string, std::uint16_t, std::less<>> schemas_;
};

struct RecordOptions {
  std::string backend;              // the broker's backend (subscriber) endpoint
  std::string out;                  // the MCAP file (created or truncated)
  std::vector<std::string> topics;  // subscription prefixes; empty = everything
  std::optional<double> duration_s;
  double progress_interval_s = 5;  // <= 0: no progress lines
  bool foxglove = true;            // also the Foxglove channels (docs/FOXGLOVE.md) drawn from what is recorded
  mcap::WriterOptions writer;
};

struct RecordSummary {
  mcap::WriterStats stats;
  double elapsed_s = 0;
};

/// Subscribes to `options.backend`, writes everything received to `options.out` until `stop` is set
/// or the duration has passed, then closes the file (summary and footer). Progress and new
/// channels are reported through `say` (one line each). Fails, with a message naming the endpoint
/// or the file, when the endpoint is malformed or the file cannot be written.
jetswarm::Result<RecordSummary> run_recording(const RecordOptions& options, const std::atomic<bool>& stop,
                                              const std::function<void(const std::string&)>& say);

/// Wall-clock time for MCAP log times: CLOCK_REALTIME in nanoseconds since the Unix epoch.
std::uint64_t realtime_ns();

}  // namespace jetswarm::record

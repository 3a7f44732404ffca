// The Foxglove channels in an MCAP file: a Converter whose messages go to an mcap::Writer, each
// channel with its JSON Schema (schema encoding "jsonschema", message encoding "json"). What
// swarm-record writes beside the raw topics and swarm-sim run --mcap writes for a simulation.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "jetswarm/foxglove/convert.hpp"
#include "jetswarm/mcap/writer.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::foxglove {

/// Frames drawn per second of log time in a file, at most (the raw `poses` keep the camera's rate).
inline constexpr double kMcapFrameRateHz = 30.0;

class McapSink {
 public:
  /// `options`' frame_period_s is raised to 1 / kMcapFrameRateHz.
  McapSink(mcap::Writer& writer, const ConverterOptions& options = default_options());

  /// Feeds one bus message to the converter and writes what it produces at `log_time_ns` (schema and
  /// channel added on a channel's first message). Fails only when the writer does.
  Result<> on_bus(std::string_view topic, std::span<const std::byte> payload, std::uint64_t log_time_ns);

  std::uint64_t messages_written() const { return written_; }

 private:
  mcap::Writer& writer_;
  Converter converter_;
  std::vector<std::optional<std::uint16_t>> channel_ids_;  // by channels() index
  std::vector<Message> out_;
  std::uint64_t written_ = 0;
};

}  // namespace jetswarm::foxglove

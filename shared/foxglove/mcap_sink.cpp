#include "jetswarm/foxglove/mcap_sink.hpp"

#include <algorithm>

namespace jetswarm::foxglove {

namespace {
ConverterOptions at_file_rate(ConverterOptions o) {
  o.frame_period_s = std::max(o.frame_period_s, 1.0 / kMcapFrameRateHz);
  return o;
}
}  // namespace

McapSink::McapSink(mcap::Writer& writer, const ConverterOptions& options)
    : writer_(writer), converter_(at_file_rate(options)), channel_ids_(channels().size()) {}

Result<> McapSink::on_bus(std::string_view topic, std::span<const std::byte> payload, std::uint64_t log_time_ns) {
  out_.clear();
  converter_.on_bus(topic, payload, log_time_ns, out_);
  for (const auto& m : out_) {
    auto& id = channel_ids_.at(m.channel);
    if (!id) {
      const auto& c = channels()[m.channel];
      const auto schema =
          writer_.add_schema(c.schema_name, "jsonschema",
                             {reinterpret_cast<const std::uint8_t*>(c.json_schema.data()), c.json_schema.size()});
      if (!schema) return Result<>::failure(schema.error());
      const auto channel = writer_.add_channel(c.topic, schema.value(), "json");
      if (!channel) return Result<>::failure(channel.error());
      id = channel.value();
    }
    const mcap::Bytes data{reinterpret_cast<const std::uint8_t*>(m.json.data()), m.json.size()};
    if (auto r = writer_.write(*id, log_time_ns, log_time_ns, data); !r) return r;
    ++written_;
  }
  return {};
}

}  // namespace jetswarm::foxglove

// What crosses the jetswarm bus, as messages in Foxglove's well-known schemas (JSON-encoded, each
// channel with its JSON Schema from @foxglove/schemas): the one conversion behind swarm-record's
// Foxglove channels, swarm-sim run --mcap and swarm-foxglove's live channels (issue 19 items 1-2).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace jetswarm::model {
struct ControlConfig;
}

namespace jetswarm::foxglove {

/// One Foxglove channel. The list is fixed (channels()), so a live server advertises it once.
struct Channel {
  std::string_view topic;        // e.g. "/jetswarm/scene"
  std::string_view schema_name;  // e.g. "foxglove.SceneUpdate"
  std::string_view json_schema;  // the JSON Schema text of schema_name
};

/// Every channel the converter can emit; a Message's `channel` indexes this span.
std::span<const Channel> channels();

struct Message {
  std::size_t channel = 0;  // index into channels()
  std::string json;         // the message, JSON-encoded (message encoding "json")
};

/// What the scene draws that the bus does not carry: the robots' geometry and the obstacles' safety circles.
struct ConverterOptions {
  double body_radius_m = 0.0;    // each robot's body (the config's [safety] body_radius_m)
  double offset_d_m = 0.0;       // the followers' offset point, for set points and distances
  double safety_margin_m = 0.0;  // an obstacle's safety circle: its radius plus this (avoidance r_robot + delta)
  double trail_s = 30.0;         // each robot's trail: its poses of the last trail_s of log time...
  double trail_step_s = 0.2;     // ...at most one per trail_step_s...
  double trail_period_s = 1.0;   // ...redrawn at most this often (its own entity, kept in between)
  double frame_period_s = 0.0;   // poses frames closer than this to the last one drawn only update (0: draw each)
  /// Each scene update deletes everything and resends every entity, trails included: for a consumer
  /// that may drop updates (a slow live client), at the cost of the trails' bytes in every one.
  bool full_updates = false;
};
/// The options of `config` (a robot's or a scenario's control configuration).
ConverterOptions options_for(const model::ControlConfig& config);
/// options_for(the default control configuration).
ConverterOptions default_options();

/// Keeps the newest poses, states, obstacles and per-group commands it has seen and turns them into
/// Foxglove messages. Not thread-safe; one per consumer.
class Converter {
 public:
  Converter();
  explicit Converter(const ConverterOptions& options);
  ~Converter();
  Converter(const Converter&) = delete;
  Converter& operator=(const Converter&) = delete;

  /// Feeds one bus message (a topic of docs/PROTOCOL.md and its payload; anything else is ignored)
  /// received at `log_time_ns` (CLOCK_REALTIME, the MCAP log time). Appends to `out` the Foxglove
  /// messages it produces: a scene update, the frame transforms and the numeric plot messages on
  /// each `poses` frame (at most one per options' frame_period_s); nothing for other topics (they
  /// update what the next scene draws). A scene update holds every entity but the trails (sent once
  /// a trail_period_s) and deletes those of the last one that are gone (a robot no longer in `poses`).
  void on_bus(std::string_view topic, std::span<const std::byte> payload, std::uint64_t log_time_ns,
              std::vector<Message>& out);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace jetswarm::foxglove

// Topic names (docs/PROTOCOL.md, "Topics"). ZeroMQ subscriptions match prefixes, so every id in a
// topic is followed by '/': subscribing to state_topic(1) = "state/1/" never matches "state/10/".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace jetswarm::bus {

inline constexpr std::string_view kPosesTopic = "poses";
inline constexpr std::string_view kObstaclesTopic = "obstacles";
inline constexpr std::string_view kFormationTopic = "cmd/formation";
inline constexpr std::string_view kGoalTopic = "cmd/goal";
inline constexpr std::string_view kPathTopic = "cmd/path";
inline constexpr std::string_view kParamsTopic = "cmd/params";
inline constexpr std::string_view kEstopTopic = "cmd/estop";
/// Since 3.3: a group's task becomes a user's controller (latched per group), and that controller's steps (never
/// latched: a step is worthless once the next exists).
inline constexpr std::string_view kExternalTopic = "cmd/external";
inline constexpr std::string_view kVelocityTopic = "cmd/velocity";
inline constexpr std::string_view kBrokerStatsTopic = "stats/broker";
/// Simulator-only (docs/PROTOCOL.md 11): the world's true poses (a `Poses` payload); never on a lab's bus.
inline constexpr std::string_view kSimTruthTopic = "sim/truth";
/// Prefix of every operator command (subscribe to it to get all of them).
inline constexpr std::string_view kCommandPrefix = "cmd/";
/// Prefixes of the per-robot topics, without the id (subscribe to them to get every robot).
inline constexpr std::string_view kPosePrefix = "pose/";
inline constexpr std::string_view kStatePrefix = "state/";
inline constexpr std::string_view kWheelsPrefix = "wheels/";
/// A subscription to "peer/<name>/" names the subscribing socket in the broker's per-subscriber statistics
/// (robots: "peer/robot/<id>/"); nothing is published under it.
inline constexpr std::string_view kPeerNamePrefix = "peer/";
/// "peer/robot/<id>/": what a robot's sockets subscribe to, to be named in stats/broker.
std::string robot_peer_name(std::uint16_t id);

/// "pose/<id>/": one robot's pose (optional per-robot copy of `poses`).
std::string pose_topic(std::uint16_t id);
/// "state/<id>/": one robot's state.
std::string state_topic(std::uint16_t id);
/// "wheels/<id>/": one simulated robot's wheel speeds.
std::string wheels_topic(std::uint16_t id);

/// Which payload a topic carries.
enum class TopicKind : std::uint8_t {
  poses,
  pose,
  obstacles,
  state,
  wheels,
  formation,
  goal,
  path,
  params,
  estop,
  broker_stats,
  external,
  velocity,
};

struct ParsedTopic {
  TopicKind kind;
  std::optional<std::uint16_t> id;  // for pose/, state/, wheels/
};

/// Parses a full topic name; nullopt for anything not in docs/PROTOCOL.md (including "state/01/",
/// "state/1" without the trailing '/', and ids above 65535).
std::optional<ParsedTopic> parse_topic(std::string_view topic);

/// True for the topics the broker latches (replays to new subscribers): cmd/* but cmd/velocity, and obstacles.
bool is_latched(std::string_view topic);

}  // namespace jetswarm::bus

#include "jetswarm/bus/topics.hpp"

#include <charconv>

namespace jetswarm::bus {

namespace {
std::string id_topic(std::string_view prefix, std::uint16_t id) {
  std::string t(prefix);
  t += std::to_string(id);
  t += '/';
  return t;
}

// Canonical decimal id followed by exactly one '/': "3/" yes; "03/", "3", "3/x", "70000/" no. One
// spelling per robot keeps prefix subscriptions and the broker's per-topic counters unambiguous.
std::optional<std::uint16_t> parse_id_suffix(std::string_view rest) {
  if (rest.size() < 2 || rest.back() != '/') return std::nullopt;
  const std::string_view digits = rest.substr(0, rest.size() - 1);
  if (digits.size() > 1 && digits.front() == '0') return std::nullopt;
  unsigned value = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (ec != std::errc{} || end != digits.data() + digits.size() || value > 0xFFFFu) return std::nullopt;
  return static_cast<std::uint16_t>(value);
}
}  // namespace

std::string pose_topic(std::uint16_t id) { return id_topic(kPosePrefix, id); }
std::string state_topic(std::uint16_t id) { return id_topic(kStatePrefix, id); }
std::string wheels_topic(std::uint16_t id) { return id_topic(kWheelsPrefix, id); }
std::string robot_peer_name(std::uint16_t id) { return id_topic(std::string(kPeerNamePrefix) + "robot/", id); }

std::optional<ParsedTopic> parse_topic(std::string_view topic) {
  struct Fixed {
    std::string_view name;
    TopicKind kind;
  };
  static constexpr Fixed kFixed[] = {
      {kPosesTopic, TopicKind::poses},         {kObstaclesTopic, TopicKind::obstacles},
      {kFormationTopic, TopicKind::formation}, {kGoalTopic, TopicKind::goal},
      {kPathTopic, TopicKind::path},           {kParamsTopic, TopicKind::params},
      {kEstopTopic, TopicKind::estop},         {kBrokerStatsTopic, TopicKind::broker_stats},
      {kExternalTopic, TopicKind::external},   {kVelocityTopic, TopicKind::velocity},
  };
  for (const auto& f : kFixed) {
    if (topic == f.name) return ParsedTopic{f.kind, std::nullopt};
  }
  struct PerRobot {
    std::string_view prefix;
    TopicKind kind;
  };
  static constexpr PerRobot kPerRobot[] = {
      {kPosePrefix, TopicKind::pose}, {kStatePrefix, TopicKind::state}, {kWheelsPrefix, TopicKind::wheels}};
  for (const auto& p : kPerRobot) {
    if (topic.starts_with(p.prefix)) {
      if (const auto id = parse_id_suffix(topic.substr(p.prefix.size()))) return ParsedTopic{p.kind, id};
      return std::nullopt;
    }
  }
  return std::nullopt;
}

bool is_latched(std::string_view topic) {
  return (topic.starts_with(kCommandPrefix) && topic != kVelocityTopic) || topic == kObstaclesTopic;
}

}  // namespace jetswarm::bus

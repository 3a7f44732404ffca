// Bus helpers for tests: bounded waits (every receive has a deadline) and a robot's command echo.
#pragma once

#include <algorithm>
#include <chrono>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "jetswarm/bus/client.hpp"

namespace jetswarm::test {

/// An operator's e-stop: one engage of id `id` (docs/PROTOCOL.md 4b).
inline bus::EstopCmd engage(std::uint64_t seq, bus::EngageId id) { return {seq, {id}, {}}; }
/// An operator's resume naming `ids`.
inline bus::EstopCmd release(std::uint64_t seq, std::vector<bus::EngageId> ids) { return {seq, {}, std::move(ids)}; }
/// Whether `word` is merged into `held` (a broker's or robot's own word, docs/PROTOCOL.md 4b): its engages in
/// force there, its releases known there and not in force.
inline bool merged_into(const bus::EstopCmd& held, const bus::EstopCmd& word) {
  const auto in = [](const std::vector<bus::EngageId>& ids, bus::EngageId id) {
    return std::find(ids.begin(), ids.end(), id) != ids.end();
  };
  for (const bus::EngageId id : word.engages)
    if (!in(held.engages, id)) return false;
  for (const bus::EngageId id : word.releases)
    if (in(held.engages, id) || !in(held.releases, id)) return false;
  return true;
}

/// An operator's view of the e-stop for process tests: the engages in force that the robots' states and the
/// broker's e-stop words show (each robot's own start engage among them), and the resume naming every one seen.
class EngageWatch {
 public:
  EngageWatch(zmq::context_t& ctx, const std::string& backend) : sub_(ctx, backend) {
    sub_.subscribe(bus::kStatePrefix);
    sub_.subscribe(bus::kEstopTopic);
  }
  /// Takes in what arrived (no wait) and returns a resume naming every engage seen so far.
  bus::EstopCmd resume(std::uint64_t seq) {
    while (auto r = sub_.receive(std::chrono::milliseconds(0))) {
      if (const auto* s = std::get_if<bus::RobotState>(&r->message))
        seen_.insert(s->estop_engages.begin(), s->estop_engages.end());
      else if (const auto* e = std::get_if<bus::EstopCmd>(&r->message))
        seen_.insert(e->engages.begin(), e->engages.end());
    }
    return release(seq, {seen_.begin(), seen_.end()});
  }

 private:
  bus::Subscriber sub_;
  std::set<bus::EngageId> seen_;
};

/// Receives until `pred` holds for a message (returned) or the timeout passes.
template <class Pred>
std::optional<bus::Received> receive_until(bus::Subscriber& sub, Pred pred,
                                           std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto r = sub.receive(std::chrono::milliseconds(20)); r && pred(*r)) return r;
  }
  return std::nullopt;
}

/// Publishes `m` every 20 ms until `sub` receives a message on its topic (connections and
/// subscriptions take a moment to propagate: ZeroMQ's "slow joiner").
inline std::optional<bus::Received> publish_until_received(
    bus::Publisher& pub, bus::Subscriber& sub, const bus::Message& m,
    std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  const std::string topic = bus::topic_of(m);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    pub.publish(m);
    if (auto r = sub.receive(std::chrono::milliseconds(20)); r && r->topic == topic) return r;
  }
  return std::nullopt;
}

/// Records the seq of a command in `echoed`, as a robot echoes it in its state (what swarm-fw does for a
/// command it applied); other messages leave `echoed` as it is.
inline void echo_seq(bus::CommandSeqs& echoed, const bus::Message& m) {
  std::visit(
      [&](const auto& c) {
        using T = std::decay_t<decltype(c)>;
        if constexpr (std::is_same_v<T, bus::GoalCmd>) echoed.goal = c.seq;
        if constexpr (std::is_same_v<T, bus::EstopCmd>) echoed.estop = c.seq;
        if constexpr (std::is_same_v<T, bus::FormationCmd>) echoed.formation = c.seq;
        if constexpr (std::is_same_v<T, bus::ParamsCmd>) echoed.params = c.seq;
        if constexpr (std::is_same_v<T, bus::PathCmd>) echoed.path = c.seq;
        if constexpr (std::is_same_v<T, bus::ExternalCmd>) echoed.external = c.seq;
      },
      m);
}

/// (topic, group) -> the payload a broker replays to a new subscriber of its latched topics.
using LatchedReplay = std::map<std::pair<std::string, std::string>, bus::Buffer>;

/// The latched slot's key, as the broker keys it: the group a group command names, an obstacle list's camera
/// (decimal), "" for every other message.
inline std::string group_of(const bus::Message& m) {
  return std::visit(
      [](const auto& c) -> std::string {
        if constexpr (requires {
                        c.seq;
                        c.group;
                      })
          return c.group;
        else if constexpr (std::is_same_v<std::decay_t<decltype(c)>, bus::Obstacles>)
          return std::to_string(c.camera_id);
        else
          return {};
      },
      m);
}

/// Everything the broker at `backend` (one endpoint) replays to a new subscriber of the latched topics: waits
/// for the e-stop (always latched) and then for 400 ms of quiet, at most 5 s in all. Undecodable payloads are
/// left out (a broker latches none). `options`: a CURVE broker's client keys.
inline LatchedReplay replay_of(const std::string& backend, const bus::SocketOptions& options = {}) {
  zmq::context_t ctx;
  bus::Subscriber sub(ctx, backend, options);
  for (auto t : {bus::kObstaclesTopic, bus::kFormationTopic, bus::kGoalTopic, bus::kPathTopic, bus::kParamsTopic,
                 bus::kEstopTopic})
    sub.subscribe(t);
  LatchedReplay out;
  const std::pair<std::string, std::string> estop{std::string(bus::kEstopTopic), ""};
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < deadline) {
    auto r = sub.receive_raw(std::chrono::milliseconds(out.contains(estop) ? 400 : 200));
    if (!r) {
      if (out.contains(estop)) break;
      continue;
    }
    const std::string topic(r->topic.to_string_view());
    const auto* data = static_cast<const std::uint8_t*>(r->payload.data());
    const bus::Buffer payload(data, data + r->payload.size());
    if (const auto d = bus::decode_message(topic, payload)) out[{topic, group_of(d.value())}] = payload;
  }
  return out;
}

}  // namespace jetswarm::test

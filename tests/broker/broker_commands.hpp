// What the broker's test files share: the names they use (`using namespace broker_test`), commands a replay shows, and
// publishing through a broker until it has handled what came before (one publisher's messages arrive in order).
#pragma once

#include <doctest/doctest.h>

#include <chrono>
#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/temp_dir.hpp"
#include "running_broker.hpp"

namespace broker_test {

using namespace jetswarm::bus;
using namespace std::chrono_literals;
using jetswarm::broker::Broker;
using jetswarm::broker::BrokerConfig;
using jetswarm::broker::find_latched;
using jetswarm::test::loopback;
using jetswarm::test::loopback_with_state_in;
using jetswarm::test::publish_until_received;
using jetswarm::test::receive_until;
using jetswarm::test::RunningBroker;
using jetswarm::test::TempDir;

inline bool is_goal(const Received& r, std::uint64_t seq) {
  const auto* g = std::get_if<GoalCmd>(&r.message);
  return g && g->seq == seq;
}

inline std::uint64_t goal_seq(const Received& r) { return std::get<GoalCmd>(r.message).seq; }

/// Publishes on `topic` via `pub`, then an Obstacles sentinel, and waits until `watcher` (subscribed to
/// obstacles) has it: everything published before the sentinel has then passed the broker.
inline void flush_through(Publisher& pub, Subscriber& watcher, double sentinel) {
  REQUIRE(publish_until_received(pub, watcher, Obstacles{sentinel, {}}));
}

inline FormationCmd group_formation(std::uint64_t seq, const std::string& group, std::uint16_t leader,
                                    std::vector<std::uint16_t> members = {}) {
  FormationCmd f;
  f.seq = seq;
  f.leader_id = leader;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.group = group;
  f.members = std::move(members);
  return f;
}

/// A group command as a replay shows it.
struct GroupCommand {
  std::string topic;
  std::string group;
  std::uint64_t seq = 0;
  bool operator==(const GroupCommand&) const = default;
};
inline std::ostream& operator<<(std::ostream& os, const GroupCommand& c) {
  return os << c.topic << "[" << c.group << "]#" << c.seq;
}

inline std::optional<GroupCommand> group_command(const Received& r) {
  return std::visit(
      [&](const auto& m) -> std::optional<GroupCommand> {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, FormationCmd> || std::is_same_v<T, GoalCmd> || std::is_same_v<T, PathCmd> ||
                      std::is_same_v<T, ParamsCmd>)
          return GroupCommand{r.topic, m.group, m.seq};
        else
          return std::nullopt;
      },
      r.message);
}

/// Publishes obstacles stamped `stamp` until `watcher` (subscribed to obstacles) gets that one: every
/// message `op` published before it has then been handled by the broker (one publisher's arrive in order).
inline void sync_through(Publisher& op, Subscriber& watcher, double stamp) {
  bool seen = false;
  for (int i = 0; i < 250 && !seen; ++i) {
    op.publish(Obstacles{stamp, {}});
    seen = receive_until(
               watcher,
               [&](const Received& r) {
                 const auto* o = std::get_if<Obstacles>(&r.message);
                 return o && o->stamp_s == stamp;
               },
               20ms)
               .has_value();
  }
  REQUIRE(seen);
}

/// Publishes `commands` in this order and returns once the broker has latched them.
inline void latch_in_order(Publisher& op, Subscriber& watcher, const std::vector<Message>& commands) {
  static double sentinel = 1000.0;
  sync_through(op, watcher, ++sentinel);  // connected: nothing published below is lost to the slow joiner
  for (const auto& m : commands) op.publish(m);
  sync_through(op, watcher, ++sentinel);
}

/// The group commands a new subscriber to cmd/ receives, in order: until `expected` came, then 200 ms
/// more (a replay comes in one burst, so any extra one shows).
inline std::vector<GroupCommand> replay_of(const std::string& backend, std::size_t expected) {
  zmq::context_t ctx;
  Subscriber late(ctx, backend);
  late.subscribe(kCommandPrefix);
  std::vector<GroupCommand> got;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  auto until = deadline;
  while (std::chrono::steady_clock::now() < until) {
    if (auto r = late.receive(10ms))
      if (auto c = group_command(*r)) got.push_back(*c);
    if (got.size() >= expected && until == deadline) until = std::chrono::steady_clock::now() + 200ms;
  }
  return got;
}

}  // namespace broker_test

namespace doctest {
template <>
struct StringMaker<std::vector<broker_test::GroupCommand>> {
  static String convert(const std::vector<broker_test::GroupCommand>& commands) {
    std::ostringstream os;
    for (const auto& c : commands) os << c << " ";
    return os.str().c_str();
  }
};
}  // namespace doctest

// Bus helpers for tests: bounded waits (every receive has a deadline) and a robot's command echo.
#pragma once

#include <chrono>
#include <optional>
#include <type_traits>
#include <variant>

#include "jetswarm/bus/client.hpp"

namespace jetswarm::test {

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
      },
      m);
}

}  // namespace jetswarm::test

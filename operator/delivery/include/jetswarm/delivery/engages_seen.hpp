// What an operator's resume names (docs/PROTOCOL.md 4b): every engage the tool has seen in force, in the
// robots' states and in the brokers' e-stop words, up to the moment the operator decides. A release names
// only these, so an e-stop pressed after that moment (by anyone) still holds.
#pragma once

#include <map>
#include <vector>

#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/bus/messages.hpp"

namespace jetswarm::delivery {

class EngagesSeen {
 public:
  /// A robot's latest state replaces what it said before.
  void on_state(const bus::RobotState& state) { robots_[state.id] = state.estop_engages; }
  /// A broker's (or an operator's) e-stop word, merged.
  void on_estop(const bus::EstopCmd& word) { brokers_.merge(word); }
  /// Every engage in force seen so far, sorted, at most bus::kMaxEstopReleases (the rest: a next resume).
  std::vector<bus::EngageId> in_force() const;
  /// The resume that releases them (seq 0: the tracker assigns it).
  bus::EstopCmd resume() const { return {0, {}, in_force()}; }
  std::size_t robots_heard() const { return robots_.size(); }
  /// How many engages the brokers' words hold in force.
  std::size_t brokers_in_force() const { return brokers_.active().size(); }

 private:
  std::map<int, std::vector<bus::EngageId>> robots_;
  bus::EstopLatch brokers_;
};

}  // namespace jetswarm::delivery

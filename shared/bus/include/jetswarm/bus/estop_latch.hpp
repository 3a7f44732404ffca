// The e-stop's order without a clock (docs/PROTOCOL.md 4b, DESIGN.md 9): every party (each broker, each robot,
// each operator tool's view) keeps the engages it has seen in force and the engages it has seen released, and
// merges every cmd/estop word into them. An engage is an id; a release names ids. Merging is a set union
// (releases win over the engage they name, and only over that one), so any order, any repeat and any number
// of copies of the same words give the same state: no word is ever dropped as a duplicate, no seq compared.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::bus {

/// 64 bits from the system's entropy, never 0: an engage id, a cmd/velocity step's source.
std::uint64_t random_id();
/// A fresh engage id (random_id): what an operator's engage, a broker's power-up and a robot's start name.
inline EngageId new_engage_id() { return random_id(); }

class EstopLatch {
 public:
  /// Merges a word: its releases, then each of its engages that is not released. True when the state changed.
  bool merge(const EstopCmd& word);
  /// Holds a new engage of this party's own (a robot's start, a broker's power-up): only a release that names
  /// it, which only someone who saw it can send, clears it.
  void engage(EngageId id);

  bool engaged() const { return !active_.empty(); }
  /// The engages in force, ascending: what a resume must name.
  const std::vector<EngageId>& active() const { return active_; }
  /// The releases known, ascending (the kMaxEstopReleases largest).
  const std::vector<EngageId>& released() const { return released_; }
  /// The whole state as one word, as a broker latches and replays it.
  EstopCmd word(std::uint64_t seq) const { return {seq, active_, released_}; }

 private:
  void add_active(EngageId id);
  std::vector<EngageId> active_;    // sorted, at most kMaxEstopEngages
  std::vector<EngageId> released_;  // sorted, at most kMaxEstopReleases
};

}  // namespace jetswarm::bus

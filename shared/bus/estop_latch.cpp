#include "jetswarm/bus/estop_latch.hpp"

#include <algorithm>

namespace jetswarm::bus {

namespace {

bool contains(const std::vector<EngageId>& sorted, EngageId id) {
  return std::binary_search(sorted.begin(), sorted.end(), id);
}

void insert(std::vector<EngageId>& sorted, EngageId id) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), id);
  if (it == sorted.end() || *it != id) sorted.insert(it, id);
}

/// One id standing for a set of engages (splitmix64 over the sorted ids, | 1: never 0). Deterministic, so two
/// parties that overflow with the same engages hold the same one; unguessable, so only a party that saw it in
/// force (after every engage it stands for) can name it in a release.
EngageId summary_of(const std::vector<EngageId>& sorted) {
  std::uint64_t h = 0x9E3779B97F4A7C15ull;
  for (const EngageId id : sorted) {
    std::uint64_t z = h ^ id;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    h = z ^ (z >> 31);
  }
  return h | 1u;
}

}  // namespace

std::uint64_t random_id() {
  std::random_device entropy;
  const std::uint64_t id = (static_cast<std::uint64_t>(entropy()) << 32) ^ entropy();
  return id == 0 ? 1 : id;
}

bool EstopLatch::merge(const EstopCmd& word) {
  const auto active_before = active_;
  const auto released_before = released_;
  for (const EngageId id : word.releases) {
    insert(released_, id);
    if (const auto it = std::lower_bound(active_.begin(), active_.end(), id); it != active_.end() && *it == id)
      active_.erase(it);
  }
  // Before the bound: an engage the same word releases is never taken in, even if its id falls off below.
  for (const EngageId id : word.engages)
    if (!contains(released_, id)) add_active(id);
  // The largest ids: a bound that is the same for every party whatever the order it heard the releases in
  // (a release that falls off is forgotten; its engage, heard again, stops the robots again).
  if (released_.size() > kMaxEstopReleases)
    released_.erase(released_.begin(), released_.end() - static_cast<std::ptrdiff_t>(kMaxEstopReleases));
  return active_ != active_before || released_ != released_before;
}

void EstopLatch::engage(EngageId id) {
  if (!contains(released_, id)) add_active(id);
}

void EstopLatch::add_active(EngageId id) {
  if (contains(active_, id)) return;
  if (active_.size() < kMaxEstopEngages) {
    insert(active_, id);
    return;
  }
  // More engages in force than a word carries: one id that a release can name only after seeing it (so after
  // every one of them) replaces them all. Dropping any instead would let a release sent before it clear it.
  auto all = active_;
  insert(all, id);
  EngageId summary = summary_of(all);
  while (contains(released_, summary)) summary = summary_of({summary});
  active_ = {summary};
}

}  // namespace jetswarm::bus

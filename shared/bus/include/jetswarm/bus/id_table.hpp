// What a reader keeps per robot id (a pose's or a state's uint16 id), found in one step: every `poses`
// entry a robot reads costs a lookup, and std::map's node walks were a fifth of swarm-sim at 100 robots
// (docs/PERFORMANCE.md). Values live in one vector sorted by id (walked in id order, as the maps were, and
// handed on as a span: control takes the neighbours so, uncopied); an index from id to position, grown to
// the largest id added (at most 65 536 slots of 4 bytes), finds one.
// Adding or erasing shifts the entries after it: robots come and go rarely, poses come at 30 Hz.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

namespace jetswarm::bus {

template <class T>
class IdTable {
 public:
  /// Ids a table holds: a robot id on the wire is a uint16.
  static constexpr int kMaxId = std::numeric_limits<std::uint16_t>::max();

  /// The entry of `id`; nullptr when there is none (or `id` is out of [0, kMaxId]).
  T* find(int id) {
    const std::size_t at = position(id);
    return at == kNone ? nullptr : &values_[at];
  }
  const T* find(int id) const {
    const std::size_t at = position(id);
    return at == kNone ? nullptr : &values_[at];
  }
  bool contains(int id) const { return position(id) != kNone; }

  /// The entry of `id`, a value-initialised one added if there was none; nullptr (nothing added) when `id`
  /// is out of [0, kMaxId]. A pointer stays valid until the next add or erase.
  T* find_or_add(int id);

  /// Erases the entry of `id`; false when there was none.
  bool erase(int id);

  /// Calls `pred(id, value)` once per entry, in id order (it may change the value), and erases those it
  /// returns true for.
  template <class Pred>
  void erase_if(Pred pred);

  std::size_t size() const { return values_.size(); }
  bool empty() const { return values_.empty(); }
  /// The ids, ascending, and their values at the same positions.
  std::span<const std::uint16_t> ids() const { return ids_; }
  std::span<const T> values() const { return values_; }
  std::span<T> values() { return values_; }

 private:
  static constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
  static bool in_range(int id) { return id >= 0 && id <= kMaxId; }
  std::size_t position(int id) const {
    if (!in_range(id) || static_cast<std::size_t>(id) >= slot_.size()) return kNone;
    const std::uint32_t s = slot_[static_cast<std::size_t>(id)];
    return s == 0 ? kNone : s - 1;
  }
  void reindex_from(std::size_t first) {
    for (std::size_t i = first; i < ids_.size(); ++i) slot_[ids_[i]] = static_cast<std::uint32_t>(i + 1);
  }
  std::vector<std::uint16_t> ids_;   // ascending
  std::vector<T> values_;            // values_[i] is the entry of ids_[i]
  std::vector<std::uint32_t> slot_;  // id -> position + 1 in ids_ and values_; 0: absent
};

template <class T>
T* IdTable<T>::find_or_add(int id) {
  if (!in_range(id)) return nullptr;
  if (T* found = find(id)) return found;
  const auto key = static_cast<std::uint16_t>(id);
  if (slot_.size() <= key) slot_.resize(std::size_t{key} + 1, 0);
  std::size_t at = ids_.size();
  while (at > 0 && ids_[at - 1] > key) --at;  // ids mostly come in increasing order: from the back
  ids_.insert(ids_.begin() + static_cast<std::ptrdiff_t>(at), key);
  values_.insert(values_.begin() + static_cast<std::ptrdiff_t>(at), T{});
  reindex_from(at);
  return &values_[at];
}

template <class T>
bool IdTable<T>::erase(int id) {
  const std::size_t at = position(id);
  if (at == kNone) return false;
  slot_[ids_[at]] = 0;
  ids_.erase(ids_.begin() + static_cast<std::ptrdiff_t>(at));
  values_.erase(values_.begin() + static_cast<std::ptrdiff_t>(at));
  reindex_from(at);
  return true;
}

template <class T>
template <class Pred>
void IdTable<T>::erase_if(Pred pred) {
  std::size_t kept = 0;
  std::size_t first_moved = kNone;
  for (std::size_t i = 0; i < ids_.size(); ++i) {
    if (pred(static_cast<int>(ids_[i]), values_[i])) {
      slot_[ids_[i]] = 0;
      if (first_moved == kNone) first_moved = kept;
      continue;
    }
    if (kept != i) {
      ids_[kept] = ids_[i];
      values_[kept] = std::move(values_[i]);
    }
    ++kept;
  }
  if (first_moved == kNone) return;
  ids_.resize(kept);
  values_.erase(values_.begin() + static_cast<std::ptrdiff_t>(kept), values_.end());
  reindex_from(first_moved);
}

}  // namespace jetswarm::bus

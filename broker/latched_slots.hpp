// The latched topics' fixed table and their slots (docs/PROTOCOL.md, section 4): which topics the broker
// caches, the slot key of a message, and the slots themselves, bounded so they never reallocate.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/messages.hpp"

namespace jetswarm::broker::detail {

using Clock = std::chrono::steady_clock;

/// The topics the broker latches: a fixed set (docs/PROTOCOL.md, section 4), so no client can grow
/// it or crowd the real commands out with invented ones. The group commands are latched per (topic,
/// group), at most bus::kMaxGroups groups each (section 4a); obstacles per camera (since 2.1: each camera's
/// complete list), at most bus::kMaxCameras; the e-stop holds one slot.
struct LatchedTopic {
  std::string_view name;
  std::size_t max_slots;  // 1: one message; more: one per group (or camera), the slot key from the payload
};
constexpr std::array<LatchedTopic, 7> kLatchedTopics = {{{bus::kObstaclesTopic, bus::kMaxCameras},
                                                         {bus::kFormationTopic, bus::kMaxGroups},
                                                         {bus::kGoalTopic, bus::kMaxGroups},
                                                         {bus::kPathTopic, bus::kMaxGroups},
                                                         {bus::kParamsTopic, bus::kMaxGroups},
                                                         {bus::kEstopTopic, 1},
                                                         {bus::kExternalTopic, bus::kMaxGroups}}};  // since 3.3
constexpr std::size_t kEstopTopic = 5;
static_assert(kLatchedTopics[kEstopTopic].name == bus::kEstopTopic);

constexpr std::size_t max_slots(std::size_t topic) { return kLatchedTopics[topic].max_slots; }
constexpr std::size_t kMaxSlots = [] {
  std::size_t n = 0;
  for (std::size_t t = 0; t < kLatchedTopics.size(); ++t) n += max_slots(t);
  return n;
}();

/// Index in kLatchedTopics, or -1.
int latched_topic(std::string_view topic);

/// The slot key of a decoded latched message: the group a group command names, the camera of an obstacle
/// list (decimal), "" for the e-stop. A view into `m` or into fixed text.
std::string_view group_of(const bus::Message& m);

/// The sequence a latched message is ordered by: a command's seq, the obstacles' stamp.
double order_of(const bus::Message& m);

/// One (topic, group)'s last valid payload. Replaced in place: no allocation while the size does not
/// grow. Slots are never removed, so one is present from its first message on.
struct Slot {
  std::size_t topic = 0;  // index in kLatchedTopics
  std::string group;      // set once, when the slot is made; compared as a string_view
  bus::Buffer payload;
  std::uint64_t arrival = 0;  // the cache's arrival count when this payload came: the replay order
  Clock::time_point last_replay{};
  bool replay_pending = false;
};

/// The latched slots by topic. Each topic's vector is reserved to its bound at construction and never
/// grows past it, so it never reallocates and pointers to slots stay valid.
class LatchedSlots {
 public:
  LatchedSlots() {
    for (std::size_t t = 0; t < kLatchedTopics.size(); ++t) by_topic_[t].reserve(max_slots(t));
  }
  std::vector<Slot>& of(std::size_t topic) { return by_topic_[topic]; }
  const std::vector<Slot>& of(std::size_t topic) const { return by_topic_[topic]; }

  Slot* find(std::size_t topic, std::string_view group) {
    for (auto& s : by_topic_[topic])
      if (s.group == group) return &s;
    return nullptr;
  }
  /// A new empty slot for (topic, group), or nullptr when the topic holds its bound of groups already.
  Slot* add(std::size_t topic, std::string_view group) {
    auto& slots = by_topic_[topic];
    if (slots.size() >= max_slots(topic)) return nullptr;
    auto& s = slots.emplace_back();
    s.topic = topic;
    s.group = group;
    return &s;
  }
  /// Every slot, oldest arrival first, into `out` (cleared; its capacity kMaxSlots avoids allocating).
  template <typename SlotPtr, typename Pred>
  void in_arrival_order(std::vector<SlotPtr>& out, Pred&& pred) {
    out.clear();
    for (auto& slots : by_topic_)
      for (auto& s : slots)
        if (pred(s)) out.push_back(&s);
    std::sort(out.begin(), out.end(), [](const Slot* a, const Slot* b) { return a->arrival < b->arrival; });
  }

 private:
  std::array<std::vector<Slot>, kLatchedTopics.size()> by_topic_;
};

LatchedEntries to_entries(LatchedSlots& slots);

}  // namespace jetswarm::broker::detail

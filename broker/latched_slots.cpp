#include "latched_slots.hpp"

#include <type_traits>
#include <variant>

namespace jetswarm::broker::detail {

int latched_topic(std::string_view topic) {
  for (std::size_t i = 0; i < kLatchedTopics.size(); ++i)
    if (topic == kLatchedTopics[i].name) return static_cast<int>(i);
  return -1;
}

namespace {

/// Camera ids 0 .. kMaxCameras-1 in decimal, the slot keys of `obstacles` (fixed text: no allocation).
struct CameraKeys {
  std::array<std::array<char, 4>, bus::kMaxCameras> text{};
};
constexpr CameraKeys kCameraKeys = [] {
  static_assert(bus::kMaxCameras <= 1000);
  CameraKeys k;
  for (std::size_t i = 0; i < bus::kMaxCameras; ++i) {
    std::size_t n = i, len = i >= 100 ? 3 : i >= 10 ? 2 : 1;
    for (std::size_t d = len; d-- > 0; n /= 10) k.text[i][d] = static_cast<char>('0' + n % 10);
  }
  return k;
}();

}  // namespace

std::string_view group_of(const bus::Message& m) {
  return std::visit(
      [](const auto& cmd) -> std::string_view {
        using T = std::decay_t<decltype(cmd)>;
        if constexpr (std::is_same_v<T, bus::Obstacles>)
          return std::string_view(kCameraKeys.text[cmd.camera_id].data());  // decode bounds camera_id
        else if constexpr (requires {
                             cmd.seq;
                             cmd.group;
                           })
          return std::string_view(cmd.group);  // a group command (bus::command_group)
        else
          return {};
      },
      m);
}

LatchedEntries to_entries(LatchedSlots& slots) {
  std::vector<const Slot*> order;
  order.reserve(kMaxSlots);
  slots.in_arrival_order(order, [](const Slot&) { return true; });
  LatchedEntries entries;
  entries.reserve(order.size());
  for (const Slot* s : order) entries.push_back({std::string(kLatchedTopics[s->topic].name), s->payload});
  return entries;
}

double order_of(const bus::Message& m) {
  return std::visit(
      [](const auto& c) -> double {
        if constexpr (requires { c.seq; })
          return static_cast<double>(c.seq);  // ms since the epoch (swarmctl): exact in a double
        else if constexpr (requires { c.stamp_s; })
          return c.stamp_s;
        else
          return 0.0;
      },
      m);
}

}  // namespace jetswarm::broker::detail

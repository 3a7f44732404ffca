#include "jetswarm/fw/mode_log.hpp"

#include <spdlog/fmt/fmt.h>

namespace jetswarm::fw {

std::optional<std::string> ModeLog::transition(bus::Mode from, bus::Mode to, double now_s) {
  const auto f = static_cast<std::size_t>(from);
  const auto t = static_cast<std::size_t>(to);
  std::string line = fmt::format("mode {} -> {}", bus::to_string(from), bus::to_string(to));
  if (f >= kModes || t >= kModes || from == bus::Mode::estop || to == bus::Mode::estop) return line;
  Kind& k = kinds_[f * kModes + t];
  if (k.logged_s && now_s - *k.logged_s < window_s_) {
    ++k.repeats;
    return std::nullopt;
  }
  if (k.repeats > 0)
    line += fmt::format(" (and {} more since the last line of it, {:.0f} s ago)", k.repeats, now_s - *k.logged_s);
  k.logged_s = now_s;
  k.repeats = 0;
  return line;
}

}  // namespace jetswarm::fw

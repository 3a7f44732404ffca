// The loop's mode transitions as log lines, each kind (from -> to) at most once per window; the repeats in
// between are counted and said with that kind's next line. A robot flapping between formation and stale
// wrote a line per camera frame (63 612 lines in 5 min at 100 robots on a loaded PC: issue 34 item 7).
// A transition into or out of the e-stop is an operator's act or its answer: always logged.
// Pure: the loop passes time in.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::fw {

class ModeLog {
 public:
  explicit ModeLog(double window_s = 10.0) : window_s_(window_s) {}

  /// The line for the transition from -> to at now_s ("mode a -> b", with " (and N more since the last
  /// line of it, T s ago)" after repeats), or nullopt for a repeat inside the window (counted).
  std::optional<std::string> transition(bus::Mode from, bus::Mode to, double now_s);

 private:
  static constexpr std::size_t kModes = static_cast<std::size_t>(bus::kLastMode) + 1;
  struct Kind {
    std::optional<double> logged_s;  // when its last line was written
    unsigned repeats = 0;            // transitions of this kind since, not written
  };
  double window_s_;
  std::array<Kind, kModes * kModes> kinds_{};
};

}  // namespace jetswarm::fw

#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "jetswarm/fw/mode_log.hpp"

using jetswarm::bus::Mode;
using jetswarm::fw::ModeLog;

namespace {

// The lines a robot flapping between formation and stale at 30 Hz writes over `seconds`.
std::vector<std::string> flap(ModeLog& log, double from_s, double seconds) {
  std::vector<std::string> lines;
  for (int i = 0; i < static_cast<int>(seconds * 30.0); ++i) {
    const double t = from_s + i / 30.0;
    for (const auto& [a, b] : {std::pair{Mode::formation, Mode::stale}, std::pair{Mode::stale, Mode::formation}})
      if (auto line = log.transition(a, b, t)) lines.push_back(*line);
  }
  return lines;
}

}  // namespace

TEST_CASE(
    "63 612 mode-transition lines in 5 min at 100 robots: a kind repeats in the log at most every 10 s, counted") {
  ModeLog log(10.0);
  const auto lines = flap(log, 0.0, 300.0);  // 18 000 transitions
  CHECK(lines.size() == 60);                 // each of the two kinds once per 10 s
  CHECK(lines.at(0) == "mode formation -> stale");
  CHECK(lines.at(1) == "mode stale -> formation");
  // The second line of a kind says how many were not written since its first.
  CHECK(lines.at(2) == "mode formation -> stale (and 299 more since the last line of it, 10 s ago)");
}

TEST_CASE("mode log: transitions into and out of the e-stop are always written, and other kinds are apart") {
  ModeLog log(10.0);
  int estop_lines = 0;
  for (int i = 0; i < 20; ++i) {
    estop_lines += log.transition(Mode::going_to_goal, Mode::estop, i * 0.1).has_value();
    estop_lines += log.transition(Mode::estop, Mode::going_to_goal, i * 0.1 + 0.05).has_value();
  }
  CHECK(estop_lines == 40);
  // A kind first seen is written at once, whatever else was repeated just before.
  CHECK(log.transition(Mode::formation, Mode::stale, 1.0).has_value());
  CHECK_FALSE(log.transition(Mode::formation, Mode::stale, 2.0).has_value());
  CHECK(log.transition(Mode::formation, Mode::formation_fallback, 2.0).has_value());
  CHECK(log.transition(Mode::formation, Mode::stale, 11.0) ==
        "mode formation -> stale (and 1 more since the last line of it, 10 s ago)");
}

// Scenario file text the tests start from: they append what their case is about (a leader, a third
// robot, a bad key) instead of each writing its own copy of the robots.
#pragma once

#include <string_view>

namespace jetswarm::test {

/// Ten seconds of robots 1 at the origin and 2 0.3 m behind it (x = -0.3 m), both facing +x: no
/// leader, no formation yet.
inline constexpr std::string_view kTwoRobotsScenario = R"(
duration_s = 10
[[robots]]
id = 1
start = [0, 0, 0]
[[robots]]
id = 2
start = [-0.3, 0, 0]
)";

}  // namespace jetswarm::test

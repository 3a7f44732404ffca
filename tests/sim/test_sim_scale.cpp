// Issue 14's swarm-scale scenarios, run as shipped: three groups of 10 and two groups of 50, all under the
// noisy conditions (30 Hz camera, 60 ms latency, 5 mm / 0.5 deg noise, +-10 % wheels on every robot).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <string>

#include "jetswarm/sim/simulator.hpp"

using namespace jetswarm;
using namespace jetswarm::sim;

namespace {
Metrics run(const std::string& name) {
  return Simulator(load_scenario(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/" + name)).run().metrics;
}
}  // namespace

TEST_CASE("three groups of 10 past obstacles, one switching formation: every goal, no collision, no stall") {
  const Metrics m = run("scale_30_groups.toml");
  CHECK(m.collisions == 0);
  CHECK(m.goal_reached);
  REQUIRE(m.groups.size() == 3);
  for (const auto& g : m.groups) CHECK(g.goal_reached);
  // The two groups that keep their formation hold it past their obstacle (measured 0.46 and 0.25 cm RMS,
  // 5.2 and 1.5 cm max); the third reshapes twice, so its error is the reshaping (slots by where the robots
  // stand: 19 cm RMS, 1.75 m max; by order, 36 cm and 3.0 m).
  CHECK(*m.groups[0].formation_rms_error_m < 0.02);
  CHECK(*m.groups[0].formation_max_error_m < 0.10);
  CHECK(*m.groups[1].formation_rms_error_m < 0.02);
  CHECK(*m.groups[1].formation_max_error_m < 0.10);
  CHECK(m.longest_stall_s < 5.0);
}

TEST_CASE("two groups of 50 crossing head-on: no collision, both goals reached, no robot stands 5 s") {
  const Metrics m = run("scale_100_crossing.toml");
  MESSAGE("collisions " << m.collisions << ", goals at " << m.groups[0].time_to_goal_s.value_or(-1) << " s and "
                        << m.groups[1].time_to_goal_s.value_or(-1) << " s, longest stall " << m.longest_stall_s
                        << " s, deadlock recoveries " << m.deadlock_recoveries);
  CHECK(m.collisions == 0);
  REQUIRE(m.groups.size() == 2);
  CHECK(m.groups[0].goal_reached);
  CHECK(m.groups[1].goal_reached);
  CHECK(m.longest_stall_s < 5.0);  // measured 2.8 s
  CHECK(m.min_robot_separation_m >= 2.0 * 0.07);
}

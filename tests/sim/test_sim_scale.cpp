// Issue 14's swarm-scale scenarios, run as shipped: three groups of 10 and two groups of 50, all under the
// noisy conditions (30 Hz camera, 60 ms latency, 5 mm / 0.5 deg noise, +-10 % wheels on every robot).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <string>

#include "jetswarm/sim/simulator.hpp"

using namespace jetswarm;
using namespace jetswarm::sim;

namespace {
Scenario scenario(const std::string& name) {
  return load_scenario(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/" + name);
}
Metrics run(const std::string& name) { return Simulator(scenario(name)).run().metrics; }
Metrics run_seed(const std::string& name, std::uint64_t seed) {
  Scenario sc = scenario(name);
  sc.seed = seed;
  return Simulator(sc).run().metrics;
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
  CHECK(m.longest_stall_s < 5.0);  // measured 2.5 s (2.8 s before issue 31)
  CHECK(m.min_robot_separation_m >= 2.0 * 0.07);
}

// Issue 31 item 1: wide formations turning in place. The turn limit of a 30-robot wedge (0.055 rad/s) or column
// (0.029 rad/s) asked the leader's wheels for 1.7-2.9 mm/s, below the drive's 5 mm/s stop: frozen for good.
TEST_CASE("a 30-robot wedge sent to a goal 90 deg to its left turns on an arc and reaches it, seeds 1-3") {
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    const Metrics m = run_seed("turn_wedge30_goal_left.toml", seed);
    INFO("seed " << seed << ": goal at " << m.time_to_goal_s.value_or(-1) << " s, max " << *m.formation_max_error_m);
    CHECK(m.goal_reached);  // measured 79 s on seeds 1-5 (before: never moved in 300 s)
    CHECK(*m.time_to_goal_s < 100.0);
    CHECK(m.collisions == 0);
    CHECK(m.longest_stall_s < 5.0);
    CHECK(m.leader_stalls == 0);
    CHECK(*m.formation_max_error_m < 0.10);  // measured 4.0-6.9 cm
  }
}

TEST_CASE("a 30-robot column told to come back turns around and reaches the goal behind it, seeds 1-3") {
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    const Metrics m = run_seed("turn_column30_goal_behind.toml", seed);
    INFO("seed " << seed << ": goal at " << m.time_to_goal_s.value_or(-1) << " s, max " << *m.formation_max_error_m);
    CHECK(m.goal_reached);  // measured 148-149 s on seeds 1-5 (before: frozen for the whole 300 s)
    CHECK(*m.time_to_goal_s < 180.0);
    CHECK(m.collisions == 0);
    CHECK(m.longest_stall_s < 5.0);
    CHECK(*m.formation_max_error_m < 0.12);  // measured 5.1-7.9 cm
  }
}

TEST_CASE("a 30-robot column on a path with a sharp 90 deg corner goes round it and reaches the path's end") {
  for (const std::uint64_t seed : {1U, 2U}) {
    const Metrics m = run_seed("turn_column30_sharp_corner.toml", seed);
    INFO("seed " << seed << ": end at " << m.time_to_goal_s.value_or(-1) << " s, off by " << *m.final_goal_error_m);
    CHECK(m.goal_reached);  // measured 75-128 s (before: stood 38 s at the corner, 3 m short at 200 s)
    CHECK(*m.final_goal_error_m < 0.05);
    CHECK(m.collisions == 0);
    CHECK(m.longest_stall_s < 5.0);
    CHECK(*m.formation_max_error_m < 0.20);  // measured 9.8-12 cm: the column's tail swings at the corner
  }
}

TEST_CASE("with the arc turned off the frozen leader is detected: stalled, counted once, in the metrics") {
  Scenario sc = scenario("turn_wedge30_goal_left.toml");
  sc.control.robot.turn_wheel_floor_factor = 0.0;  // the turn as before issue 31 (no floor: no recovery either)
  sc.duration_s = 30.0;
  const Metrics m = Simulator(sc).run().metrics;
  CHECK_FALSE(m.goal_reached);
  CHECK(m.leader_stalls == 1);
  CHECK(m.longest_stall_s > 20.0);
}

// Issue 31 item 2: a path leader drove through obstacles (the path law came before any avoidance).
TEST_CASE("a 30-robot wedge on a path past an obstacle goes around it as a whole and rejoins the path") {
  const Metrics m = run("path_wedge30_obstacle.toml");
  MESSAGE("formation RMS " << *m.formation_rms_moving_error_m << ", max " << *m.formation_max_error_m
                           << ", leader clearance " << m.min_leader_obstacle_clearance_m << ", any robot "
                           << m.min_obstacle_clearance_m);
  CHECK(m.goal_reached);
  CHECK(*m.final_goal_error_m < 0.05);
  CHECK(m.collisions == 0);
  CHECK(m.min_leader_obstacle_clearance_m > 2.0);  // the wedge's footprint (2.2 m beside the leader) kept off
  CHECK(m.min_obstacle_clearance_m > 0.15);        // measured 0.20 m (the limit cycle's r_robot + delta)
  CHECK(*m.formation_rms_moving_error_m < 0.02);   // measured 1.1 cm (before: 21 cm)
  CHECK(*m.formation_max_error_m < 0.25);          // measured 16 cm while it turns back (before: 3.4 m)
  CHECK(m.longest_stall_s < 5.0);
}

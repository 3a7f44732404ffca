#include <doctest/doctest.h>

#include <array>
#include <string>
#include <vector>

#include "jetswarm/control/right_of_way.hpp"
#include "jetswarm/control/robot.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

namespace {
// A grid-like formation behind a leader at the origin heading east (+x): 0.8 m each side, 1.5 m long.
constexpr Footprint kGrid{0.8, 0.8, 1.5};
constexpr double kFront = 0.07;  // the leader's body
constexpr double kSpeed = 0.1;

// The figures below are worked out for a 0.3 m margin (round numbers), whatever the default.
YieldParams margin_0_3() {
  YieldParams p;
  p.margin_m = 0.3;
  return p;
}

YieldLimit limit_for(const CrossingRobot& r) {
  const std::array<CrossingRobot, 1> one{r};
  return yield_limit({0.0, 0.0, 0.0}, kGrid, kFront, kSpeed, one, margin_0_3());
}
}  // namespace

TEST_CASE("of two different groups exactly one has the right of way, and the order has no cycle") {
  const std::vector<std::string> names{"", "a", "b", "east", "west", "z"};
  for (const auto& g : names)
    for (const auto& h : names) {
      if (g == h) {
        CHECK_FALSE(has_right_of_way(g, h));  // one group: nobody yields
      } else {
        CHECK(has_right_of_way(g, h) != has_right_of_way(h, g));
      }
    }
  // Transitive: a before b before c, so a before c (the first group that meets others never waits).
  CHECK(has_right_of_way("a", "b"));
  CHECK(has_right_of_way("b", "c"));
  CHECK(has_right_of_way("a", "c"));
}

TEST_CASE("a robot crossing ahead from the right slows the leader so it reaches the band once it has left") {
  // 3 m to the south of a point 2 m ahead, northbound at 0.08 m/s: inside the band (|y| <= 1.1 m) from 23.75 s
  // to 51.25 s, across x in 2 +- 0.3 m. The front (0.07 m) may cover 1.63 m in 51.25 s: 0.0318 m/s.
  const YieldLimit y = limit_for({7, {2.0, -3.0}, {0.0, 0.08}});
  REQUIRE(y.yielding_to == 7);
  CHECK(y.speed_mps == doctest::Approx(1.63 / 51.25).epsilon(1e-9));
  CHECK(y.speed_mps > 0.0);  // scheduled, not stopped: it keeps moving while the other passes
  // The same from the left, southbound.
  CHECK(limit_for({7, {2.0, 3.0}, {0.0, -0.08}}).speed_mps == doctest::Approx(1.63 / 51.25).epsilon(1e-9));
}

TEST_CASE("a robot at the band's edge holds the leader there") {
  // Crossing 0.2 m ahead of the axle: the front (0.07 m) is already inside the band's margin (from -0.1 m).
  const YieldLimit y = limit_for({7, {0.2, -1.2}, {0.0, 0.08}});
  REQUIRE(y.yielding_to == 7);
  CHECK(y.speed_mps == 0.0);
}

TEST_CASE("robots the leader need not wait for set no limit") {
  SUBCASE("crossing behind the formation's tail") {
    CHECK_FALSE(limit_for({7, {-2.0, -3.0}, {0.0, 0.08}}).yielding_to);
  }
  SUBCASE("the formation will have passed before it comes") {
    // In the band from 48.75 s, when the tail (-1.5 m) is at 3.4 m, past the band's far side (2.3 m).
    CHECK_FALSE(limit_for({7, {2.0, -5.0}, {0.0, 0.08}}).yielding_to);
  }
  SUBCASE("stopped in the path: waiting for it would never end (the safety filter handles it)") {
    CHECK_FALSE(limit_for({7, {2.0, 0.0}, {0.0, 0.0}}).yielding_to);
  }
  SUBCASE("head-on: slowing does not let it past") {
    CHECK_FALSE(limit_for({7, {3.0, 0.0}, {-0.08, 0.0}}).yielding_to);
  }
  SUBCASE("moving away from the path") { CHECK_FALSE(limit_for({7, {2.0, -3.0}, {0.0, -0.08}}).yielding_to); }
  SUBCASE("beyond the range") { CHECK_FALSE(limit_for({7, {2.0, -9.0}, {0.0, 0.08}}).yielding_to); }
  SUBCASE("the front has entered its band deeper than the margin: the formation drives on and clears it") {
    CHECK_FALSE(limit_for({7, {-0.4, -1.2}, {0.0, 0.08}}).yielding_to);
  }
}

TEST_CASE("two leaders meeting at a crossing in lock step: exactly one yields, whatever the names") {
  // Leader 1 northbound from 3 m south of the crossing, leader 2 eastbound from 3 m west of it, both at speed:
  // the same geometry seen from either side, decided on the same camera frame.
  const std::array<std::pair<std::string, std::string>, 2> namings{{{"a", "b"}, {"b", "a"}}};
  for (const auto& [g1, g2] : namings) {
    CAPTURE(g1);
    RobotController c1(1, RobotParams{}, LeaderParams{}, FormationGains{});
    RobotController c2(2, RobotParams{}, LeaderParams{}, FormationGains{});
    c1.set_formation(Formation{1, {}});
    c2.set_formation(Formation{2, {}});
    c1.set_leader_task(GoalTask{{0.0, 3.0}, 0.08}, 0.0);
    c2.set_leader_task(GoalTask{{3.0, 0.0}, 0.08}, 0.0);
    const PoseStamped p1{{0.0, -3.0, kPi / 2.0}, 0.95};
    const PoseStamped p2{{-3.0, 0.0, 0.0}, 0.95};
    // The hosts compare the names (RobotApp, from each state's group).
    const std::array<NeighbourInput, 1> sees1{NeighbourInput{2, p2, {0.08, 0.0}, 0.95, has_right_of_way(g2, g1)}};
    const std::array<NeighbourInput, 1> sees2{NeighbourInput{1, p1, {0.08, 0.0}, 0.95, has_right_of_way(g1, g2)}};
    RobotInput in1;
    in1.time_s = 1.0;
    in1.self = p1;
    in1.neighbours = sees1;
    RobotInput in2 = in1;
    in2.self = p2;
    in2.neighbours = sees2;
    const RobotOutput o1 = c1.step(in1);
    const RobotOutput o2 = c2.step(in2);
    CHECK(o1.yielding_to.has_value() != o2.yielding_to.has_value());
    const RobotOutput& yields = o1.yielding_to ? o1 : o2;
    const RobotOutput& goes = o1.yielding_to ? o2 : o1;
    CHECK((o1.yielding_to ? g1 : g2) == "b");  // the name that sorts later yields
    CHECK(yields.wheels.applied.v_mps < goes.wheels.applied.v_mps);
    CHECK(goes.wheels.applied.v_mps > 0.05);
  }
}

TEST_CASE("a robot without the right of way is never yielded to, and yield_range_m = 0 switches the rule off") {
  RobotParams off;
  off.yield.range_m = 0.0;
  for (const auto& [right_of_way, params] :
       std::vector<std::pair<bool, RobotParams>>{{false, RobotParams{}}, {true, off}}) {
    RobotController c(2, params, LeaderParams{}, FormationGains{});
    c.set_formation(Formation{2, {}});
    c.set_leader_task(GoalTask{{3.0, 0.0}, 0.08}, 0.0);
    const std::array<NeighbourInput, 1> sees{
        NeighbourInput{1, PoseStamped{{0.0, -3.0, kPi / 2.0}, 0.95}, {0.08, 0.0}, 0.95, right_of_way}};
    RobotInput in;
    in.time_s = 1.0;
    in.self = PoseStamped{{-3.0, 0.0, 0.0}, 0.95};
    in.neighbours = sees;
    CHECK_FALSE(c.step(in).yielding_to);
  }
}

TEST_CASE("a robot comes across the path only from outside the band, moving into it") {
  const Pose2 leader{0.0, 0.0, 0.0};
  const YieldParams p = margin_0_3();
  CHECK(comes_across(leader, kGrid, {7, {2.0, -3.0}, {0.0, 0.08}}, p));         // from the right, northbound
  CHECK(comes_across(leader, kGrid, {7, {2.0, 3.0}, {-0.04, -0.07}}, p));       // from the left, at 60 deg
  CHECK_FALSE(comes_across(leader, kGrid, {7, {2.0, -3.0}, {0.0, -0.08}}, p));  // moving away
  CHECK_FALSE(comes_across(leader, kGrid, {7, {6.0, 0.5}, {-0.08, 0.0}}, p));   // head-on, in the band
  // A head-on robot deflected sideways by the filter is in the band when first seen: not across.
  CHECK_FALSE(comes_across(leader, kGrid, {7, {1.0, 0.5}, {0.0, 0.08}}, p));
  CHECK_FALSE(comes_across(leader, kGrid, {7, {2.0, -3.0}, {0.0, 0.0}}, p));  // standing still
}

TEST_CASE("two groups met head-on: neither leader slows, even for robots the filter deflects across its path") {
  // Leader 2 (of the group without the right of way) eastbound; robot 1 first seen 5 m ahead westbound, then
  // deflected: 1 m ahead, moving north across the band. Classified head-on when first seen, it stays so.
  RobotController c(2, RobotParams{}, LeaderParams{}, FormationGains{});
  c.set_formation(Formation{2, {}});
  c.set_leader_task(GoalTask{{8.0, 0.0}, 0.08}, 0.0);
  RobotInput in;
  in.time_s = 1.0;
  in.self = PoseStamped{{0.0, 0.0, 0.0}, 0.95};
  std::array<NeighbourInput, 1> sees{NeighbourInput{1, PoseStamped{{5.0, 0.0, kPi}, 0.95}, {0.08, 0.0}, 0.95, true}};
  in.neighbours = sees;
  CHECK_FALSE(c.step(in).yielding_to);
  in.time_s = 1.1;
  in.self = PoseStamped{{0.0, 0.0, 0.0}, 1.05};
  sees[0] = NeighbourInput{1, PoseStamped{{1.0, -1.0, kPi / 2.0}, 1.05}, {0.08, 0.0}, 1.05, true};
  CHECK_FALSE(c.step(in).yielding_to);
  // A controller that first sees it there, coming across from the right, yields.
  RobotController fresh(2, RobotParams{}, LeaderParams{}, FormationGains{});
  fresh.set_formation(Formation{2, {}});
  fresh.set_leader_task(GoalTask{{8.0, 0.0}, 0.08}, 0.0);
  CHECK(fresh.step(in).yielding_to == 1);
}

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "jetswarm/control/robot.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

namespace {
RobotController leader_going_east() {
  RobotController c(1, RobotParams{}, LeaderParams{}, FormationGains{});
  c.set_leader_task(GoalTask{{5.0, 0.0}, 0.1}, 0.0);
  return c;
}

// Robots 1 (the leader), 2 and 3 in the 0.3 m triangle, offset points 0.05 m ahead.
Formation triangle() {
  const std::vector<int> ids{1, 2, 3};
  return *formation_preset("triangle", ids, 0.3, 0.05);
}

RobotController member_of(const Formation& f, int id) {
  RobotController c(id, RobotParams{}, LeaderParams{}, FormationGains{});
  c.set_formation(f);
  return c;
}
}  // namespace

TEST_CASE("a fresh pose drives, the same pose older than the timeout stops the wheels") {
  RobotController c = leader_going_east();
  RobotInput in;
  in.time_s = 1.0;
  in.self = PoseStamped{{0, 0, 0}, 0.95};
  const RobotOutput moving = c.step(in);
  CHECK(moving.mode == Mode::GoingToGoal);
  CHECK(moving.wheels.left_mps > 0.0);
  in.time_s = 1.5;  // pose now 0.55 s old > 0.4 s
  const RobotOutput stale = c.step(in);
  CHECK(stale.mode == Mode::Stale);
  CHECK(stale.wheels.left_mps == 0.0);
  CHECK(stale.wheels.right_mps == 0.0);
}

TEST_CASE("no pose at all and e-stop both command exact zero") {
  RobotController c = leader_going_east();
  RobotInput in;
  in.time_s = 1.0;
  CHECK(c.step(in).mode == Mode::Stale);
  in.self = PoseStamped{{0, 0, 0}, 1.0};
  in.estop = true;
  const RobotOutput out = c.step(in);
  CHECK(out.mode == Mode::Estop);
  CHECK(out.wheels.applied.v_mps == 0.0);
}

TEST_CASE("the own pose is predicted through the camera latency with the applied commands") {
  RobotController c = leader_going_east();
  RobotInput in;
  in.self = PoseStamped{{0, 0, 0}, 0.0};
  double v = 0.0;
  for (int k = 0; k <= 5; ++k) {  // 50 Hz steps, all on the same (ageing) capture
    in.time_s = 0.02 * k;
    v = c.step(in).wheels.applied.v_mps;
  }
  in.time_s = 0.12;
  const RobotOutput out = c.step(in);
  // The estimate moved forward by what the robot commanded since the capture (~0.1 m/s for 0.12 s).
  CHECK(out.estimate.x_m == doctest::Approx(v * 0.12).epsilon(0.05));
}

TEST_CASE("a follower whose leader's state is stale stops") {
  RobotController c(2, RobotParams{}, LeaderParams{}, FormationGains{});
  Formation f;
  f.leader_id = 1;
  f.followers.push_back({2, LPsiSpec{1, 0.3, kPi, BearingFrame::Leader}});
  c.set_formation(f);
  std::vector<NeighbourInput> n{{1, PoseStamped{{0, 0, 0}, 1.0}, {0.1, 0.0}, 1.0}};
  RobotInput in;
  in.time_s = 1.0;
  in.self = PoseStamped{{-0.5, 0, 0}, 1.0};
  in.neighbours = n;
  CHECK(c.step(in).mode == Mode::Formation);
  n[0].state_time_s = 0.5;  // 0.5 s old
  const RobotOutput out = c.step(in);
  CHECK(out.mode == Mode::Stale);
  CHECK(out.wheels.left_mps == 0.0);
}

TEST_CASE("a follower whose leader is lost re-attaches to the nearest live robot of its formation") {
  const Formation f = triangle();
  RobotController c3 = member_of(f, 3);
  // Robot 2 (one of robot 3's two l-l leaders) has gone silent: its state is 2 s old.
  std::vector<NeighbourInput> n{{1, PoseStamped{{0, 0, 0}, 10.0}, {0.05, 0.0}, 10.0},
                                {2, PoseStamped{{-0.25, -0.25, 0}, 10.0}, {0.05, 0.0}, 8.0}};
  RobotInput in;
  in.time_s = 10.0;
  in.self = PoseStamped{{-0.3, 0.05, 0}, 10.0};
  in.neighbours = n;
  const RobotOutput out = c3.step(in);
  CHECK(out.mode == Mode::FormationFallback);
  REQUIRE(out.reattached_to.has_value());
  CHECK(*out.reattached_to == 1);
  CHECK(out.nominal.v_mps != 0.0);  // it drives (the wheels send a command this small as the drive's exact zero)
  // Its target is where the triangle puts it relative to robot 1 (the shape), not wherever it stands.
  const auto shape = formation_shape(f, 0.05);
  REQUIRE(out.target_point.has_value());
  CHECK((*out.target_point - (shape.at(3) + Vec2(0.05, 0.0))).norm() < 1e-9);

  // When robot 2 is back, robot 3 returns to its own l-l law.
  n[1].state_time_s = 10.0;
  in.time_s = 10.02;
  CHECK(c3.step(in).mode == Mode::Formation);
}

TEST_CASE("a follower never re-attaches to a robot that follows it: with no other live robot it stops") {
  RobotController c2 = member_of(triangle(), 2);
  // The leader (1) is lost; robot 3 is live but follows robot 2.
  std::vector<NeighbourInput> n{{1, PoseStamped{{0, 0, 0}, 8.0}, {0.05, 0.0}, 8.0},
                                {3, PoseStamped{{-0.3, 0.05, 0}, 10.0}, {0.05, 0.0}, 10.0}};
  RobotInput in;
  in.time_s = 10.0;
  in.self = PoseStamped{{-0.25, -0.25, 0}, 10.0};
  in.neighbours = n;
  const RobotOutput out = c2.step(in);
  CHECK(out.mode == Mode::Stale);
  CHECK(out.wheels.left_mps == 0.0);
  CHECK(out.wheels.right_mps == 0.0);
}

TEST_CASE("a formation change switches the role without a restart") {
  RobotController c = member_of(triangle(), 2);
  CHECK(c.is_follower());
  CHECK_FALSE(c.is_leader());
  const std::vector<int> new_ids{2, 1, 3};
  c.set_formation(*formation_preset("column", new_ids, 0.3, 0.05));
  CHECK(c.is_leader());
  CHECK_FALSE(c.is_follower());
}

namespace {
Formation wedge_of(int n) {
  std::vector<int> ids;
  for (int i = 1; i <= n; ++i) ids.push_back(i);
  return *formation_preset("wedge", ids, 0.3, 0.05);
}
}  // namespace

TEST_CASE("a wide formation's leader turns no faster than its outermost follower can follow") {
  // Issue 14: a 30-robot wedge (4.5 m to its outer robots) at a 90 deg corner swung them 7 m out.
  RobotParams p;
  for (const int n : {3, 10, 30, 100}) {
    RobotController c(1, p, LeaderParams{}, FormationGains{});
    const Formation f = wedge_of(n);
    c.set_formation(f);
    double reach = 0.0;
    for (const auto& [id, pos] : formation_shape(f, p.offset_d_m))
      reach = std::max(reach, (pos + Vec2(p.offset_d_m, 0.0)).norm());
    const double limit = p.formation_turn_share * p.max_wheel_speed_mps / reach;
    CHECK(c.max_turn_radps() == doctest::Approx(limit));
    c.set_leader_task(GoalTask{{0.0, 5.0}, 0.08}, 0.0);  // the goal 90 deg to the left
    RobotInput in;
    double w_max = 0.0;
    for (int k = 0; k < 50; ++k) {
      in.time_s = 0.02 * k;
      in.self = PoseStamped{{0, 0, 0}, in.time_s};
      const RobotOutput out = c.step(in);
      w_max = std::max(w_max, std::abs(out.wheels.applied.w_radps));
      CHECK(out.turn_limited);
    }
    INFO("n = " << n << ", limit " << limit);
    CHECK(w_max <= limit + 1e-9);
  }
  // Without followers nothing limits the leader's turn.
  RobotController alone(1, p, LeaderParams{}, FormationGains{});
  CHECK(std::isinf(alone.max_turn_radps()));
}

namespace {
// A wedge's leader at the origin facing +x, stepped at 50 Hz by a camera that sees it wherever `at` says.
struct TurningLeader {
  RobotParams params;
  RobotController c;
  explicit TurningLeader(int n, Vec2 goal, RobotParams p = {}) : params(p), c(1, p, LeaderParams{}, FormationGains{}) {
    c.set_formation(wedge_of(n));
    c.set_leader_task(GoalTask{goal, 0.08}, 0.0);
  }
  RobotOutput step(double t_s, const Pose2& at) {
    RobotInput in;
    in.time_s = t_s;
    in.self = PoseStamped{at, t_s};
    return c.step(in);
  }
};
}  // namespace

TEST_CASE("a wide formation's leader turning in place drives an arc its wheels perform, at the formation's rate") {
  // Issue 31: the turn limit of a 30-robot wedge (0.055 rad/s) asked +-2.9 mm/s of the wheels in place, below
  // the drive's 5 mm/s stop: the leader never turned. On an arc its slower wheel runs at twice the stop.
  TurningLeader l(30, {0.0, 4.0});
  const double floor = l.params.turn_wheel_floor_factor * l.params.wheel_stop_below_mps;
  const RobotOutput out = l.step(0.0, {0, 0, 0});
  CHECK(out.turn_limited);
  CHECK(out.turn_on_arc);
  CHECK(std::min(std::abs(out.wheels.left_mps), std::abs(out.wheels.right_mps)) >= floor - 1e-9);
  CHECK(out.wheels.left_mps > 0.0);  // forward, both wheels
  CHECK(out.wheels.applied.w_radps == doctest::Approx(l.c.max_turn_radps()));
  CHECK(out.wheels.applied.v_mps == doctest::Approx(l.c.max_turn_radps() * l.params.half_separation_m + floor));
}

TEST_CASE("a wide formation's leader turns in place near its goal: an arc could circle a goal beside it") {
  TurningLeader l(30, {0.0, 0.3});  // the arc (radius 0.24 m) would pass around this goal
  const double floor = l.params.turn_wheel_floor_factor * l.params.wheel_stop_below_mps;
  const RobotOutput out = l.step(0.0, {0, 0, 0});
  CHECK_FALSE(out.turn_on_arc);
  CHECK(out.wheels.applied.v_mps == doctest::Approx(0.0).epsilon(1e-9));
  CHECK(std::abs(out.wheels.left_mps) == doctest::Approx(floor));  // in place at a rate the drive performs
  CHECK(out.wheels.right_mps == doctest::Approx(floor));
}

TEST_CASE("a leader whose camera sees no progress is stalled after stall_after_s, counted once, and recovers") {
  TurningLeader l(30, {0.0, 4.0});
  const double r = l.params.half_separation_m;
  const double floor_radps = l.params.turn_wheel_floor_factor * l.params.wheel_stop_below_mps / r;
  const double after = l.params.stall.after_s;
  // The wheels turn but the camera sees the robot where it was (held, blocked): no progress.
  RobotOutput out;
  double t = 0.0;
  for (; t < after - 0.1; t += 0.02) {
    out = l.step(t, {0, 0, 0});
    REQUIRE_FALSE(out.stalled);
  }
  for (; t < after + 0.5; t += 0.02) out = l.step(t, {0, 0, 0});
  CHECK(out.stalled);
  CHECK(out.stalls == 1);
  // Recovering: the formation's limit is lifted to what the drive performs in place.
  CHECK(std::abs(out.wheels.applied.w_radps) == doctest::Approx(floor_radps));
  for (; t < 3.0 * after; t += 0.02) out = l.step(t, {0, 0, 0});
  CHECK(out.stalls == 1);  // one stall, however long
  // Progress (the camera sees it turn by 0.1 rad) ends the stall; a second one counts again.
  out = l.step(t, {0, 0, 0.1});
  CHECK_FALSE(out.stalled);
  for (const double t0 = t; t < t0 + after + 0.5; t += 0.02) out = l.step(t, {0, 0, 0.1});
  CHECK(out.stalls == 2);
}

TEST_CASE("camera noise is not progress, and a leader with nothing to do is never stalled") {
  StallMonitor m;
  std::mt19937 rng(7);
  std::normal_distribution<double> xy(0.0, 0.005);
  std::normal_distribution<double> heading(0.0, 0.5 * kPi / 180.0);
  bool stalled = false;
  for (double t = 0.0; t < 10.0; t += 1.0 / 30.0) stalled = m.update(t, {xy(rng), xy(rng), heading(rng)}, true);
  CHECK(stalled);
  CHECK(m.count() == 1);
  StallMonitor idle;
  for (double t = 0.0; t < 20.0; t += 0.1) CHECK_FALSE(idle.update(t, {0, 0, 0}, false));
  // After a gap in the steps (stopped, stale) the wait starts afresh.
  StallMonitor gap;
  CHECK_FALSE(gap.update(0.0, {0, 0, 0}, true));
  CHECK_FALSE(gap.update(4.0, {0, 0, 0}, true));
}

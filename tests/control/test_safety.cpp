#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "jetswarm/control/robot.hpp"
#include "jetswarm/control/safety.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

TEST_CASE("half-plane projection: feasible nominal is returned unchanged, else the nearest feasible point") {
  const std::array<HalfPlane, 1> one{HalfPlane{{1.0, 0.0}, 0.5}};  // u_x <= 0.5
  CHECK(project_onto_half_planes({0.2, 1.0}, one)->x() == 0.2);
  const auto p = project_onto_half_planes({2.0, 1.0}, one);
  CHECK(p->x() == doctest::Approx(0.5));
  CHECK(p->y() == doctest::Approx(1.0));
  // A corner: u_x <= 0.5 and u_y <= 0.25 -> nearest point to (2, 1) is the vertex.
  const std::array<HalfPlane, 2> two{HalfPlane{{1.0, 0.0}, 0.5}, HalfPlane{{0.0, 1.0}, 0.25}};
  const auto v = project_onto_half_planes({2.0, 1.0}, two);
  CHECK(v->x() == doctest::Approx(0.5));
  CHECK(v->y() == doctest::Approx(0.25));
  // Contradictory: u_x <= -1 and -u_x <= -1 (u_x >= 1).
  const std::array<HalfPlane, 2> none{HalfPlane{{1.0, 0.0}, -1.0}, HalfPlane{{-1.0, 0.0}, -1.0}};
  CHECK_FALSE(project_onto_half_planes({0.0, 0.0}, none).has_value());
}

TEST_CASE("a safe command passes the filter untouched") {
  SafetyFilter f;
  const std::vector<Pose2> others{{3.0, 3.0, 0.0}};
  const std::vector<Circle> obstacles{{{-3.0, 0.0}, 0.3}};
  const Twist nominal{0.2, 0.7};
  const auto out = f.filter({0.0, 0.0, 0.0}, nominal, others, obstacles, 0.0);
  CHECK_FALSE(out.modified);
  CHECK(out.twist.v_mps == nominal.v_mps);
  CHECK(out.twist.w_radps == nominal.w_radps);
}

namespace {
// Two robots driving straight at each other, each filtering its own command.
double head_on_min_distance(double offset_y, int* deadlocks, double* worst_goal_error, const SafetyParams& p = {}) {
  std::array<SafetyFilter, 2> filters{SafetyFilter(p), SafetyFilter(p)};
  std::array<Pose2, 2> pose{Pose2{0.0, 0.0, 0.0}, Pose2{2.0, offset_y, kPi}};
  const std::array<Vec2, 2> goal{Vec2{2.0, offset_y}, Vec2{0.0, 0.0}};
  double min_d = 1e9;
  for (int k = 0; k < 6000; ++k) {  // 120 s at 50 Hz
    const double t = 0.02 * k;
    std::array<Twist, 2> u{};
    for (int i = 0; i < 2; ++i) {
      const Vec2 to = goal[static_cast<std::size_t>(i)] - pose[static_cast<std::size_t>(i)].position();
      const auto g = go_to_goal(pose[static_cast<std::size_t>(i)], std::atan2(to.y(), to.x()), 0.0, to.norm(), 0.2, {});
      const std::array<Pose2, 1> other{pose[static_cast<std::size_t>(1 - i)]};
      u[static_cast<std::size_t>(i)] =
          filters[static_cast<std::size_t>(i)].filter(pose[static_cast<std::size_t>(i)], g.twist, other, {}, t).twist;
    }
    for (std::size_t i = 0; i < 2; ++i) pose[i] = integrate_unicycle(pose[i], to_wheels(u[i], 0.06, 0.5).applied, 0.02);
    min_d = std::min(min_d, (pose[0].position() - pose[1].position()).norm());
  }
  *worst_goal_error = std::max((pose[0].position() - goal[0]).norm(), (pose[1].position() - goal[1]).norm());
  *deadlocks =
      filters[0].filter(pose[0], {}, {}, {}, 200.0).deadlocks + filters[1].filter(pose[1], {}, {}, {}, 200.0).deadlocks;
  return min_d;
}
}  // namespace

TEST_CASE("two robots swapping places head-on keep the safety distance and both arrive") {
  int deadlocks = 0;
  double goal_error = 0.0;
  const double min_d = head_on_min_distance(0.0, &deadlocks, &goal_error);
  MESSAGE("deadlock recoveries: " << deadlocks);
  CHECK(min_d >= SafetyParams{}.safety_distance_m - 0.01);
  CHECK(goal_error < 0.05);
}

TEST_CASE("a goal right behind an obstacle, without the limit cycle: the stall is detected and broken") {
  SafetyFilter f;
  const std::vector<Circle> obstacles{{{1.0, 0.0}, 0.3}};
  Pose2 robot{0.0, 0.0, 0.0};
  const Vec2 goal{2.0, 0.0};
  double min_gap = 1e9;
  int deadlocks = 0;
  for (int k = 0; k < 6000; ++k) {
    const Vec2 to = goal - robot.position();
    const auto g = go_to_goal(robot, std::atan2(to.y(), to.x()), 0.0, to.norm(), 0.2, {});
    const auto out = f.filter(robot, g.twist, {}, obstacles, 0.02 * k);
    deadlocks = out.deadlocks;
    robot = integrate_unicycle(robot, to_wheels(out.twist, 0.06, 0.5).applied, 0.02);
    min_gap = std::min(min_gap, (robot.position() - obstacles[0].center).norm() - 0.3 - SafetyParams{}.body_radius_m);
  }
  CHECK(min_gap > 0.0);
  CHECK(deadlocks >= 1);
  CHECK((robot.position() - goal).norm() < 0.05);
}

TEST_CASE("a robot driven straight at an obstacle never touches it") {
  SafetyFilter f;
  const std::vector<Circle> obstacles{{{1.0, 0.0}, 0.3}};
  Pose2 robot{0.0, 0.0, 0.0};
  double min_gap = 1e9;
  for (int k = 0; k < 1000; ++k) {
    const auto out = f.filter(robot, {0.3, 0.0}, {}, obstacles, 0.02 * k);
    robot = integrate_unicycle(robot, out.twist, 0.02);
    min_gap = std::min(min_gap, (robot.position() - obstacles[0].center).norm() - 0.3 - SafetyParams{}.body_radius_m);
  }
  CHECK(min_gap > 0.0);
  CHECK(min_gap < 0.05);  // it got close: the filter is not simply stopping far away
}

TEST_CASE("squeezed between two robots closer than the safety distance: no safe command, stop") {
  SafetyFilter f;
  const std::vector<Pose2> others{{0.1, 0.0, kPi}, {-0.1, 0.0, 0.0}};
  const auto out = f.filter({0.0, 0.0, 0.0}, {0.2, 0.0}, others, {}, 0.0);
  CHECK(out.infeasible);
  CHECK(out.twist.v_mps == 0.0);
  CHECK(out.twist.w_radps == 0.0);
}

TEST_CASE("the arena's walls hold a robot inside") {
  SafetyParams p;
  p.arena = Arena{{0.0, 0.0}, {2.0, 2.0}};
  SafetyFilter f(p);
  Pose2 robot{1.0, 1.0, 0.0};
  for (int k = 0; k < 1000; ++k)
    robot = integrate_unicycle(robot, f.filter(robot, {0.3, 0.0}, {}, {}, 0.02 * k).twist, 0.02);
  CHECK(robot.x_m < 2.0 - p.body_radius_m);
}

TEST_CASE("the leader's orbit grows by the formation's footprint on the obstacle's side") {
  const std::array<int, 3> ids{1, 2, 3};
  const Formation f = *formation_preset("abreast", ids, 0.5, 0.05);
  const Footprint fp = formation_footprint(f, 0.05, 0.07);
  CHECK(fp.left_m == doctest::Approx(0.57));
  CHECK(fp.right_m == doctest::Approx(0.57));
}

TEST_CASE("safety distance below two bodies: refused by the check, and the filter keeps the bodies apart anyway") {
  SafetyParams p;
  p.body_radius_m = 0.15;
  p.safety_distance_m = 0.16;  // the old default with 0.15 m bodies: they could overlap by up to 14 cm
  const auto problem = check_safety_params(p);
  REQUIRE_FALSE(problem.ok());
  CHECK(problem.error().message.find("must be at least 2 x body_radius_m = 0.3 m") == 0);
  CHECK(check_safety_params(SafetyParams{}).ok());
  CHECK(SafetyParams{}.safety_distance_m == doctest::Approx(default_safety_distance_m(0.07)));
  int deadlocks = 0;
  double goal_error = 0.0;
  const double min_d = head_on_min_distance(0.0, &deadlocks, &goal_error, p);
  MESSAGE("0.15 m bodies, safety_distance_m 0.16: closest axle centres " << min_d << " m");
  CHECK(min_d >= 2.0 * p.body_radius_m - 0.01);
}

namespace {
// A neighbour as the step sees it: a camera pose `age_s` old and the twist its state says it applies.
struct Seen {
  int id;
  Pose2 pose;
  Twist applied;
  double age_s;
};

std::vector<NeighbourInput> inputs_at(const std::vector<Seen>& seen, double t) {
  std::vector<NeighbourInput> out;
  for (const auto& s : seen) out.push_back({s.id, PoseStamped{s.pose, t - s.age_s}, s.applied, t - 0.02});
  return out;
}
}  // namespace

// issue 14 item 3: the step skips neighbours too far to constrain the filter before predicting them.
// Both filter ranges: the default 1 m and 0.05 m, where a robot driving at us from just beyond
// "cutoff + offsets" is brought into range by its own prediction (a cull without the travel term
// would drop it, and the near-neighbour checks below would fail).
TEST_CASE(
    "spatial culling: far neighbours change no output, near ones and one the prediction brings near are avoided") {
  for (const double range : {1.0, 0.05}) {
    CAPTURE(range);
    RobotParams params;
    params.safety.range_m = range;
    const SafetyParams& sp = params.safety;
    // Near: one ahead driving at us (seen at 0.29 m, 0.1 s ago, at 0.5 m/s: predicted at 0.24 m), one
    // beside us standing.
    const std::vector<Seen> near{{2, {0.29, 0.0, kPi}, {0.5, 0.0}, 0.1}, {3, {0.05, -0.3, 0.0}, {}, 0.06}};
    // Far: 60 robots moving in all directions, each 1 mm to 3 m beyond what its prediction could bring
    // within the filter's cutoff.
    std::vector<Seen> all = near;
    for (int k = 0; k < 60; ++k) {
      const double v = 0.5 * (k % 6) / 5.0;
      const double age = 0.05 * (k % 5);
      const double horizon = std::min(age, params.max_prediction_s);
      const double reach = robot_cutoff_m(sp) + 2.0 * sp.projection_d_m + v * horizon;
      const double r = reach + 0.001 + 0.05 * (k % 60);
      const double a = 2.0 * kPi * k / 60.0;
      all.push_back({10 + k, {r * std::cos(a), r * std::sin(a), a + kPi}, {v, 0.3 * ((k % 3) - 1)}, age});
    }
    auto make = [&] {
      RobotController c(1, params, LeaderParams{}, FormationGains{});
      c.set_leader_task(GoalTask{{5.0, 0.0}, 0.1}, 0.0);
      return c;
    };
    RobotController with_near = make();
    RobotController with_all = make();
    SafetyFilter reference(sp);  // the filter over every neighbour, predicted, none culled
    Pose2 self{0.0, 0.0, 0.0};
    int modified = 0;
    double closest = 1e9;
    for (int k = 1; k <= 100; ++k) {  // 2 s at 50 Hz
      const double t = 0.02 * k;
      const auto in_near = inputs_at(near, t);
      const auto in_all = inputs_at(all, t);
      RobotInput a;
      a.time_s = t;
      a.self = PoseStamped{self, t};
      a.neighbours = in_near;
      RobotInput b = a;
      b.neighbours = in_all;
      const RobotOutput out_a = with_near.step(a);
      const RobotOutput out_b = with_all.step(b);
      REQUIRE(out_a.wheels.left_mps == out_b.wheels.left_mps);
      REQUIRE(out_a.wheels.right_mps == out_b.wheels.right_mps);
      REQUIRE(out_a.safety.twist.v_mps == out_b.safety.twist.v_mps);
      REQUIRE(out_a.safety.twist.w_radps == out_b.safety.twist.w_radps);
      REQUIRE(out_a.safety.modified == out_b.safety.modified);
      REQUIRE(out_a.mode == out_b.mode);
      std::vector<Pose2> predicted;
      for (const auto& n : in_all)  // as the step predicts: through the age, at most max_prediction_s
        predicted.push_back(integrate_unicycle(n.pose->pose, n.applied,
                                               std::clamp(t - n.pose->capture_time_s, 0.0, params.max_prediction_s)));
      const auto ref = reference.filter(out_b.estimate, out_b.nominal, predicted, {}, t);
      REQUIRE(ref.twist.v_mps == out_b.safety.twist.v_mps);
      REQUIRE(ref.twist.w_radps == out_b.safety.twist.w_radps);
      modified += out_b.safety.modified;
      closest = std::min(closest, (self.position() - predicted[0].position()).norm());
      self = integrate_unicycle(self, out_b.wheels.applied, 0.02);
    }
    MESSAGE("range " << range << " m: filter modified " << modified << " of 100 steps, closest to the oncoming robot "
                     << closest << " m");
    CHECK(modified > 50);                           // the oncoming robot holds it back
    CHECK(closest >= sp.safety_distance_m - 1e-3);  // never closer than D_s to where it is predicted
  }
}

TEST_CASE("spatial culling keeps the law's leader: a follower 2 m behind its leader, beyond the cull, follows it") {
  RobotParams params;
  Formation f;
  f.leader_id = 1;
  f.followers.push_back({2, LPsiSpec{1, 2.0, kPi, BearingFrame::Leader}});
  RobotController c(2, params, LeaderParams{}, FormationGains{});
  c.set_formation(f);
  REQUIRE(2.0 > robot_cutoff_m(params.safety) + 0.5);
  const std::vector<NeighbourInput> n{{1, PoseStamped{{0.5, 0.0, 0.0}, 0.94}, {0.2, 0.0}, 0.98}};
  RobotInput in;
  in.time_s = 1.0;
  in.self = PoseStamped{{-2.0, 0.0, 0.0}, 0.94};
  in.neighbours = n;
  const RobotOutput out = c.step(in);
  CHECK(out.mode == Mode::Formation);
  CHECK(out.wheels.applied.v_mps > 0.1);  // closing up on a leader 2.5 m ahead at 0.2 m/s
}

TEST_CASE("integrated_offset_point is integrate_unicycle's offset point bit for bit, on arcs, lines and wraps") {
  // The filter's prediction of every robot near takes the shortcut: any difference would move a robot.
  const double d_m = 0.05;
  const std::vector<Pose2> starts{{0.3, -1.2, 0.4}, {-2.0, 0.7, 3.1}, {1.0, 1.0, -3.1}, {0.0, 0.0, kPi}};
  const std::vector<Twist> twists{{0.2, 0.0}, {0.25, 1.5}, {-0.1, -2.0}, {0.3, 1e-10}, {0.0, 0.0}, {0.1, 40.0}};
  for (const auto& p : starts)
    for (const auto& u : twists)
      for (double dt_s : {0.0, 0.02, 0.1, 0.35}) {
        CAPTURE(p.heading_rad);
        CAPTURE(u.w_radps);
        CAPTURE(dt_s);
        const Vec2 expected = integrate_unicycle(p, u, dt_s).offset_point(d_m);
        const Vec2 got = integrated_offset_point(p, u, dt_s, d_m);
        CHECK(got.x() == expected.x());  // exact: the same operations on the same values
        CHECK(got.y() == expected.y());
      }
}

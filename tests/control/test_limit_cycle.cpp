#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "jetswarm/control/leader.hpp"
#include "jetswarm/control/limit_cycle.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

TEST_CASE("limit-cycle field: the orbit r_v is invariant and s = +1 turns clockwise") {
  const double rv = 0.5;
  const FieldSample f = limit_cycle_field({rv, 0.0}, 0.0, rv, 1.0 / (rv * rv), +1);
  CHECK(f.heading_rad == doctest::Approx(-kPi / 2));  // at +x, clockwise means heading -y
  const FieldSample ccw = limit_cycle_field({rv, 0.0}, 0.0, rv, 1.0 / (rv * rv), -1);
  CHECK(ccw.heading_rad == doctest::Approx(kPi / 2));
}

TEST_CASE("limit-cycle curvature on the orbit is 1 / r_v (analytic, along the field)") {
  const double rv = 0.8;
  const double a = 0.7;
  const Vec2 p = rv * unit(a);
  const double heading = a - kPi / 2;  // clockwise tangent
  const FieldSample f = limit_cycle_field(p, heading, rv, 2.0 / (rv * rv), +1);
  CHECK(std::abs(f.curvature_per_m) == doctest::Approx(1.0 / rv).epsilon(1e-9));
}

TEST_CASE("overlapping obstacles merge into their enclosing circle") {
  const std::vector<Circle> obs{{{0.0, 0.0}, 0.2}, {{0.5, 0.0}, 0.2}};
  const auto merged = merge_obstacles(obs, 0.3);  // gap 0.1 < 0.3
  REQUIRE(merged.size() == 1);
  CHECK(merged[0].radius_m == doctest::Approx(0.45));
  CHECK(merged[0].center.x() == doctest::Approx(0.25));
  CHECK(merge_obstacles(obs, 0.05).size() == 2);  // gap 0.1 >= 0.05: kept apart
}

namespace {
struct Run {
  double min_gap_m = 1e9;  // smallest distance to an obstacle centre minus its radius
  bool reached = false;
  double time_s = 0.0;
};

// `seen` is called with every pose the robot passes.
Run drive(Pose2 robot, Vec2 goal, std::vector<Circle> obstacles, LimitCycleParams lc, double speed = 0.1,
          const std::function<void(const Pose2&)>& seen = {}) {
  LeaderParams params;
  params.avoidance = lc;
  LeaderController leader(params);
  leader.set_task(GoalTask{goal, speed}, 0.0);
  Run run;
  for (double t = 0.0; t < 300.0 && !run.reached; t += 0.01) {
    const auto out = leader.update(robot, t, obstacles);
    run.reached = out.goal_reached;
    run.time_s = t;
    robot = integrate_unicycle(robot, out.twist, 0.01);
    if (seen) seen(robot);
    for (const auto& o : obstacles)
      run.min_gap_m = std::min(run.min_gap_m, (robot.position() - o.center).norm() - o.radius_m);
  }
  return run;
}
}  // namespace

TEST_CASE("leader goes around the paper's obstacle (simulation c) and keeps its clearance") {
  LimitCycleParams lc;
  lc.robot_radius_m = 0.1;
  lc.delta_m = 0.8;
  const Run run = drive({3.0, 6.0, kPi / 4}, {5.5, 7.4}, {{{4.4, 7.2}, 0.2}}, lc, 0.1);
  CHECK(run.reached);
  // Robot centre stays at least r_robot + 0.9 delta from the obstacle's body.
  CHECK(run.min_gap_m >= lc.robot_radius_m + 0.9 * lc.delta_m);
}

TEST_CASE("two overlapping obstacles on the path are passed without chattering or collision") {
  LimitCycleParams lc;
  lc.robot_radius_m = 0.08;
  lc.delta_m = 0.1;
  const Run run = drive({0.0, 0.0, 0.0}, {3.0, 0.05}, {{{1.4, 0.1}, 0.2}, {{1.7, -0.15}, 0.2}}, lc);
  CHECK(run.reached);
  CHECK(run.min_gap_m > lc.robot_radius_m);
}

TEST_CASE("a goal inside an obstacle's orbit is reached by shrinking the orbit, not orbited forever") {
  LimitCycleParams lc;
  lc.robot_radius_m = 0.1;
  lc.delta_m = 0.3;
  const Run run = drive({0.0, 0.0, 0.0}, {1.0 + 0.45, 0.0}, {{{1.0, 0.0}, 0.2}}, lc);
  CHECK(run.reached);
  CHECK(run.min_gap_m > lc.robot_radius_m);
}

TEST_CASE("a goal inside the obstacle itself is reported unreachable and the leader stops") {
  LeaderController leader;
  leader.set_task(GoalTask{{1.0, 0.0}, 0.1}, 0.0);
  const std::vector<Circle> obs{{{1.0, 0.0}, 0.3}};
  const auto out = leader.update({0.0, 0.0, 0.0}, 0.0, obs);
  CHECK(out.unreachable);
  CHECK(out.twist.v_mps == 0.0);
  CHECK(out.twist.w_radps == 0.0);
}

TEST_CASE("a robot that starts inside a safety circle first leaves it") {
  LimitCycleParams lc;
  lc.robot_radius_m = 0.1;
  lc.delta_m = 0.3;
  LimitCycleAvoider avoider(lc);
  const std::vector<Circle> obs{{{0.0, 0.0}, 0.2}};
  Pose2 robot{0.35, 0.0, kPi};  // inside r_v = 0.6, facing the obstacle, goal beyond it
  const Vec2 goal{-2.0, 0.0};
  double max_dist = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const auto a = avoider.update(robot, goal, obs);
    const GoalCommand c =
        go_to_goal(robot, a.heading_rad, a.curvature_per_m, (goal - robot.position()).norm(), 0.1, {});
    robot = integrate_unicycle(robot, c.twist, 0.01);
    max_dist = std::max(max_dist, robot.position().norm());
    CHECK(robot.position().norm() > 0.2 + 0.05);  // never into the body
  }
  CHECK(max_dist > 0.55);
}

TEST_CASE(
    "goal latch under pose noise and outliers: a stopped leader never drives again, a sustained push releases it") {
  LeaderController leader;
  const Vec2 goal{1.0, 0.0};
  leader.set_task(GoalTask{goal, 0.1}, 0.0);
  Pose2 robot{0.0, 0.0, 0.0};
  double t = 0.0;
  bool reached = false;
  for (; t < 60.0 && !reached; t += 0.02) {
    const auto out = leader.update(robot, t, {});
    reached = out.goal_reached;
    robot = integrate_unicycle(robot, out.twist, 0.02);
  }
  REQUIRE(reached);
  // 60 s at 50 Hz of 5 mm / 0.5 deg Gaussian noise, and every 2 s a one-frame outlier of 4, 6 or 10 cm.
  std::mt19937 rng(7);
  std::normal_distribution<double> xy(0.0, 0.005);
  std::normal_distribution<double> th(0.0, 0.5 * kPi / 180.0);
  int restarts = 0;
  bool stopped = true;
  for (int k = 0; k < 3000; ++k) {
    t += 0.02;
    Pose2 seen{robot.x_m + xy(rng), robot.y_m + xy(rng), robot.heading_rad + th(rng)};
    if (k % 100 == 50) seen.x_m += std::array<double, 3>{0.04, 0.06, 0.10}[static_cast<std::size_t>(k / 100) % 3];
    const auto out = leader.update(seen, t, {});
    const bool now_stopped = out.goal_reached && out.twist.v_mps == 0.0 && out.twist.w_radps == 0.0;
    if (stopped && !now_stopped) ++restarts;
    stopped = now_stopped;
    robot = integrate_unicycle(robot, out.twist, 0.02);
  }
  MESSAGE("restarts at the goal under noise and outliers: " << restarts);
  CHECK(restarts == 0);
  // Pushed 0.3 m away and held there: released after release_after_s, it drives back and stops again.
  robot.x_m += 0.3;
  bool drove = false;
  for (int k = 0; k < 3000 && !(drove && reached); ++k) {
    t += 0.02;
    const auto out = leader.update(robot, t, {});
    drove = drove || !out.goal_reached;
    reached = out.goal_reached;
    robot = integrate_unicycle(robot, out.twist, 0.02);
  }
  CHECK(drove);
  CHECK(reached);
  CHECK((robot.position() - goal).norm() <= GoalGains{}.tolerance_m + 1e-9);
}

namespace {
// The leader of a formation `left` and `right` wide drives from (0, 0) to (8, 0) past obstacles at
// x = 4, y = +-(half_gap + radius); returns the leader's largest |y| near x = 4 and whether it arrived.
struct Pass {
  double y_at_obstacles_m = 0.0;
  bool reached = false;
  double min_gap_m = 1e9;
};
Pass pass_two(double free_gap_m, double left_m, double right_m) {
  const double radius = 0.2;
  const double half = 0.5 * free_gap_m + radius;
  const std::vector<Circle> obstacles{{{4.0, half}, radius}, {{4.0, -half}, radius}};
  LimitCycleParams lc;
  lc.footprint_left_m = left_m;
  lc.footprint_right_m = right_m;
  Pass pass;
  const Run run = drive({0.0, 0.0, 0.0}, {8.0, 0.0}, obstacles, lc, 0.1, [&](const Pose2& robot) {
    if (std::abs(robot.x_m - 4.0) < 0.1) pass.y_at_obstacles_m = std::max(pass.y_at_obstacles_m, std::abs(robot.y_m));
  });
  pass.reached = run.reached;
  pass.min_gap_m = run.min_gap_m;
  return pass;
}
}  // namespace

TEST_CASE("the merge gap is the formation's footprint on both sides plus r_robot + delta beyond each") {
  LimitCycleParams lc;
  lc.robot_radius_m = 0.1;
  lc.delta_m = 0.1;
  lc.footprint_left_m = 0.82;
  lc.footprint_right_m = 0.67;
  CHECK(merge_gap_m(lc) == doctest::Approx(0.4 + 0.82 + 0.67));
}

TEST_CASE("a gap wider than the formation's footprint is not merged and the leader goes between") {
  // Wedge of 10 at 0.3 m: 0.82 m left, 0.67 m right. Needs 0.82 + 0.67 + 2 (0.1 + 0.1) = 1.89 m.
  const Pass pass = pass_two(1.97, 0.82, 0.67);
  CHECK(pass.reached);
  CHECK(pass.y_at_obstacles_m < 0.2);  // between the obstacles, whose bodies start at |y| = 0.985
}

TEST_CASE("a gap narrower than the formation's footprint is merged and the leader goes around both") {
  const Pass pass = pass_two(1.6, 0.82, 0.67);
  CHECK(pass.reached);
  // Outside the outer obstacle's body (|y| up to 1.2) by r_robot + delta and the footprint on that side.
  CHECK(pass.y_at_obstacles_m > 1.2 + 0.2 + 0.67 - 0.05);
}

TEST_CASE("two merged pairs whose enclosing circles are close but whose obstacles are not stay apart") {
  // Pairs A-B and C-D, 0.3 m gaps, each merge (enclosing circles of radius 0.55 at y = 0 and y = 2).
  // The circles' free gap is 0.9 m, under the 1.0 m merge gap, but every obstacle of one pair is
  // 1.28 m from the other's circle: the leader on either orbit keeps the formation clear of the other
  // pair. Merging circle with circle took both pairs into one circle (and a longer detour).
  const std::vector<Circle> obs{{{-0.35, 0.0}, 0.2}, {{0.35, 0.0}, 0.2}, {{-0.35, 2.0}, 0.2}, {{0.35, 2.0}, 0.2}};
  const auto merged = merge_obstacles(obs, 1.0);
  REQUIRE(merged.size() == 2);
  CHECK(merged[0].radius_m == doctest::Approx(0.55));
  CHECK(merged[1].radius_m == doctest::Approx(0.55));
  CHECK(merge_obstacles(obs, 1.3).size() == 1);  // a wider formation cannot pass: one circle
}

namespace {
struct PathRun {
  double min_gap_m = 1e9;      // smallest distance of the leader to an obstacle's body
  double final_error_m = 1e9;  // from the path's end
  double delay_s = 0.0;        // how long the path's clock was held by the detour
  bool avoided = false;        // the limit cycle was active at some step
};

PathRun drive_path(const PolylineReference& path, const std::vector<Circle>& obstacles, LimitCycleParams lc) {
  LeaderParams params;
  params.avoidance = lc;
  LeaderController leader(params);
  leader.set_task(path, 0.0);
  Pose2 robot{path.waypoints().front().x(), path.waypoints().front().y(), 0.0};
  PathRun run;
  for (double t = 0.0; t < path.duration_s() + 60.0; t += 0.02) {
    const auto out = leader.update(robot, t, obstacles);
    run.avoided = run.avoided || out.avoidance.active;
    robot = integrate_unicycle(robot, out.twist, 0.02);
    for (const auto& o : obstacles)
      run.min_gap_m = std::min(run.min_gap_m, (robot.position() - o.center).norm() - o.radius_m);
  }
  run.final_error_m = (robot.position() - path.waypoints().back()).norm();
  run.delay_s = leader.path_delay_s();
  return run;
}
}  // namespace

TEST_CASE("a path leader goes around an obstacle on its path and rejoins the path past it") {
  // Issue 31: line and path tasks returned the path law before any avoidance and drove through obstacles.
  const PolylineReference path({{0.0, 0.0}, {6.0, 0.0}}, 0.1);
  LimitCycleParams lc;
  const PathRun run = drive_path(path, {{{3.0, 0.05}, 0.2}}, lc);
  CHECK(run.avoided);
  CHECK(run.min_gap_m >= lc.robot_radius_m + 0.9 * lc.delta_m);  // the orbit r_robot + delta, 10 % for its entry
  CHECK(run.delay_s > 0.0);                                      // the path's clock waited for the detour
  CHECK(run.final_error_m < 0.03);
}

TEST_CASE("a path leader keeps its formation's footprint off an obstacle, on the side it passes") {
  const PolylineReference path({{0.0, 0.0}, {8.0, 0.0}}, 0.1);
  LimitCycleParams lc;
  lc.footprint_left_m = 0.8;  // a wedge's wing beyond the leader on each side
  lc.footprint_right_m = 0.8;
  const PathRun run = drive_path(path, {{{4.0, 0.1}, 0.2}}, lc);
  CHECK(run.avoided);
  CHECK(run.min_gap_m >= lc.robot_radius_m + 0.9 * lc.delta_m + lc.footprint_right_m);
  CHECK(run.final_error_m < 0.03);
}

TEST_CASE("a path leader with no obstacle near its path tracks it as before, its clock never held") {
  const PolylineReference path({{0.0, 0.0}, {3.0, 0.0}, {3.0, 3.0}}, 0.1, 0.5);
  const PathRun run = drive_path(path, {{{1.5, 2.0}, 0.2}}, LimitCycleParams{});
  CHECK_FALSE(run.avoided);
  CHECK(run.delay_s == 0.0);
  CHECK(run.final_error_m < 0.03);
}

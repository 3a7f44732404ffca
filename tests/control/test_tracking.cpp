#include <doctest/doctest.h>

#include <cmath>

#include "jetswarm/control/tracking.hpp"

using namespace jetswarm;
using namespace jetswarm::control;

TEST_CASE("tracking error is the reference expressed in the robot frame") {
  // Robot at origin facing +y; reference 1 m ahead (+y) and 0.5 m to its right (+x).
  const TrackingError e = tracking_error({0, 0, kPi / 2}, {0.5, 1.0, kPi / 2 + 0.3});
  CHECK(e.along_m == doctest::Approx(1.0));
  CHECK(e.lateral_m == doctest::Approx(-0.5));
  CHECK(e.heading_rad == doctest::Approx(0.3));
}

TEST_CASE("kanayama law on the paper's line converges from the paper's start (simulation a)") {
  // Given the reference line from (2, 1) at 45 deg, 0.04 m/s, and the robot at (2.18, 1, 90 deg)
  const LineReference ref{{2.0, 1.0}, kPi / 4, 0.04};
  Pose2 robot{2.18, 1.0, kPi / 2};
  const TrackingGains gains;
  double worst_late = 0.0;
  for (int k = 0; k < 60000; ++k) {  // 60 s at 1 kHz, Euler-free exact integration
    const double t = k * 1e-3;
    const Reference r = ref.at(t);
    const Twist u = kanayama(tracking_error(robot, r.pose), r.twist, gains);
    robot = integrate_unicycle(robot, u, 1e-3);
    if (t > 40.0) worst_late = std::max(worst_late, (robot.position() - ref.at(t + 1e-3).pose.position()).norm());
  }
  // Then after convergence the position error is far below the 1 mm requirement
  CHECK(worst_late < 1e-4);
}

TEST_CASE("polyline reference walks the segments at constant speed and stops at the end") {
  const PolylineReference p({{0, 0}, {1, 0}, {1, 1}}, 0.5);
  CHECK(p.duration_s() == doctest::Approx(4.0));
  const Reference mid = p.at(3.0);
  CHECK(mid.pose.x_m == doctest::Approx(1.0));
  CHECK(mid.pose.y_m == doctest::Approx(0.5));
  CHECK(mid.pose.heading_rad == doctest::Approx(kPi / 2));
  CHECK(p.at(10.0).twist.v_mps == 0.0);
}

TEST_CASE("go-to-goal stops inside the tolerance instead of circling the goal") {
  const GoalGains g;
  Pose2 robot{0, 0, kPi / 2};  // facing away from the goal's direction
  const Vec2 goal{0.5, 0.0};
  bool reached = false;
  double t = 0.0;
  for (; t < 60.0 && !reached; t += 0.02) {
    const Vec2 to = goal - robot.position();
    const GoalCommand c = go_to_goal(robot, std::atan2(to.y(), to.x()), 0.0, to.norm(), 0.1, g);
    reached = c.reached;
    robot = integrate_unicycle(robot, c.twist, 0.02);
  }
  CHECK(reached);
  CHECK((robot.position() - goal).norm() <= g.tolerance_m);
  const GoalCommand at_goal = go_to_goal(robot, 0.0, 0.0, (goal - robot.position()).norm(), 0.1, g);
  CHECK(at_goal.twist.v_mps == 0.0);
  CHECK(at_goal.twist.w_radps == 0.0);
}

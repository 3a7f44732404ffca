#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "jetswarm/control/leader.hpp"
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

TEST_CASE("a rounded polyline corner is an arc of the corner radius tangent to both legs") {
  const double r = 1.0;
  const double v = 0.1;
  const PolylineReference p({{0, 0}, {4, 0}, {4, 4}}, v, r);
  // Legs shortened by R tan(45 deg) = R each, plus a quarter circle.
  CHECK(p.length_m() == doctest::Approx(3.0 + 0.5 * kPi * r + 3.0));
  CHECK(p.duration_s() == doctest::Approx(p.length_m() / v));
  REQUIRE(p.pieces().size() == 3);
  CHECK(p.pieces()[1].curvature_per_m == doctest::Approx(1.0 / r));  // a left turn
  const Vec2 centre{3.0, 1.0};
  const double dt = 0.05;
  Reference prev = p.at(0.0);
  double worst_jump = 0.0;
  double worst_heading_jump = 0.0;
  for (double t = dt; t <= p.duration_s() + 1.0; t += dt) {
    const Reference ref = p.at(t);
    const Vec2 pos = ref.pose.position();
    worst_jump = std::max(worst_jump, (pos - prev.pose.position()).norm());
    worst_heading_jump =
        std::max(worst_heading_jump, std::abs(wrap_angle(ref.pose.heading_rad - prev.pose.heading_rad)));
    const double s = v * t;
    if (s > 3.0 + 1e-6 && s < 3.0 + 0.5 * kPi * r - 1e-6) {
      CHECK((pos - centre).norm() == doctest::Approx(r).epsilon(1e-9));
      CHECK(ref.twist.w_radps == doctest::Approx(v / r));  // feed-forward w = v / R
      // The heading is the arc's tangent (counter-clockwise about the centre).
      const Vec2 rel = pos - centre;
      CHECK(std::abs(wrap_angle(ref.pose.heading_rad - std::atan2(rel.y(), rel.x()) - 0.5 * kPi)) < 1e-9);
    } else if (s < 3.0 - 1e-6 || (s > 3.0 + 0.5 * kPi * r + 1e-6 && s < p.length_m())) {
      CHECK(ref.twist.w_radps == 0.0);
    }
    prev = ref;
  }
  // Position and heading continuous: no step larger than one sample's travel (v dt) or turn (v dt / R).
  CHECK(worst_jump <= v * dt + 1e-9);
  CHECK(worst_heading_jump <= v * dt / r + 1e-9);
  const Reference end = p.at(1e3);
  CHECK(end.pose.x_m == doctest::Approx(4.0));
  CHECK(end.pose.y_m == doctest::Approx(4.0));
  CHECK(end.twist.v_mps == 0.0);
  CHECK(end.twist.w_radps == 0.0);
}

TEST_CASE("a corner radius too large for its legs shrinks to fit and radius 0 keeps the sharp corner") {
  // Inner leg (1, 0)-(1, 1) is 1 m long: each of its two corners may take half of it.
  const PolylineReference p({{0, 0}, {1, 0}, {1, 1}, {0, 1}}, 0.1, 5.0);
  REQUIRE(p.pieces().size() == 4);                               // leg, arc, arc, leg: the inner leg is all arcs
  CHECK(p.pieces()[1].curvature_per_m == doctest::Approx(2.0));  // R = 0.5: half the inner leg
  CHECK(p.pieces()[2].curvature_per_m == doctest::Approx(2.0));
  CHECK(p.length_m() == doctest::Approx(0.5 + 2.0 * 0.5 * kPi * 0.5 + 0.5));
  const PolylineReference sharp({{0, 0}, {1, 0}, {1, 1}}, 0.5, 0.0);
  CHECK(sharp.length_m() == doctest::Approx(2.0));
  CHECK(sharp.at(3.0).pose.heading_rad == doctest::Approx(kPi / 2));
  CHECK(sharp.at(1.0).twist.w_radps == 0.0);
}

TEST_CASE("the leader tracks a rounded 90 deg corner with a small error and turns at v / R") {
  const double r = 0.8;
  const double v = 0.08;
  LeaderController leader;
  leader.set_task(PolylineReference({{0, 0}, {3, 0}, {3, 3}}, v, r), 0.0);
  Pose2 robot{0.0, 0.0, 0.0};
  double worst = 0.0;
  double peak_w = 0.0;
  const double dt = 0.01;
  for (double t = 0.0; t < 3.0 * 2.0 / v; t += dt) {
    const auto out = leader.update(robot, t, {});
    REQUIRE(out.reference);
    worst = std::max(worst, (robot.position() - out.reference->pose.position()).norm());
    peak_w = std::max(peak_w, std::abs(out.twist.w_radps));
    robot = integrate_unicycle(robot, out.twist, dt);
  }
  CHECK(worst < 0.005);         // within 5 mm all the way round
  CHECK(peak_w < 1.2 * v / r);  // no spin at the corner: the turn rate stays near v / R
  CHECK((robot.position() - Vec2(3.0, 3.0)).norm() < 0.01);
  // The same corner sharp: the leader spins on the spot at the corner.
  LeaderController sharp;
  sharp.set_task(PolylineReference({{0, 0}, {3, 0}, {3, 3}}, v, 0.0), 0.0);
  robot = {0.0, 0.0, 0.0};
  double sharp_w = 0.0;
  for (double t = 0.0; t < 3.0 * 2.0 / v; t += dt) {
    const auto out = sharp.update(robot, t, {});
    sharp_w = std::max(sharp_w, std::abs(out.twist.w_radps));
    robot = integrate_unicycle(robot, out.twist, dt);
  }
  CHECK(sharp_w > 3.0 * v / r);
}

// The simulated floor integrates lazily (one exact arc per constant wheel command, docs/PERFORMANCE.md):
// these pin it to what a step every millisecond gives, timeouts included, and wrap_angle's shortcut to
// what remainder() gives.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "jetswarm/control/wheels.hpp"
#include "jetswarm/geometry.hpp"
#include "jetswarm/sim/floor.hpp"

using namespace jetswarm;

namespace {

double wrap_by_remainder(double a_rad) {  // wrap_angle before its in-range shortcut
  double a = std::remainder(a_rad, 2.0 * kPi);
  if (a <= -kPi) a += 2.0 * kPi;
  return a;
}

}  // namespace

TEST_CASE("wrap_angle's in-range shortcut returns what remainder returns, bit for bit") {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> angles{0.0, -0.0, kPi, -kPi, 2.0 * kPi, -2.0 * kPi, 3.0 * kPi, -3.0 * kPi, 1e6, -1e6};
  for (const double a : {kPi, -kPi}) {
    angles.push_back(std::nextafter(a, inf));
    angles.push_back(std::nextafter(a, -inf));
  }
  for (int k = -4000; k <= 4000; ++k) angles.push_back(0.00237 * k);
  for (const double a : angles) {
    CAPTURE(a);
    const double want = wrap_by_remainder(a);
    CHECK(std::signbit(wrap_angle(a)) == std::signbit(want));
    CHECK(wrap_angle(a) == want);
  }
  CHECK(wrap_angle(-kPi) == kPi);  // (-pi, pi]
}

TEST_CASE("the lazy world moves every robot as a step every millisecond does, and stops it at the wheel timeout") {
  sim::Scenario sc;
  sc.camera.rate_hz = 30.0;
  sc.camera.latency_s = 0.0;
  for (const int id : {7, 2}) {  // ids out of order and not 0..n-1: commands must find their robot
    sim::RobotSetup r;
    r.id = id;
    r.start = {0.1 * id, -0.2, 0.3};
    r.left_gain = 1.1;
    r.right_gain = 0.9;
    sc.robots.push_back(r);
  }
  const double half = sc.control.robot.half_separation_m;
  sim::World world(sc, 0.0);
  std::vector<Pose2> reference{sc.robots[0].start, sc.robots[1].start};
  std::vector<Twist> twist(2);
  const double dt = 0.001;
  const int last_command_step = 1000;  // commands every 20 ms up to 1 s, then silence
  std::size_t frames = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * dt;
    if (k % 20 == 0 && k <= last_command_step) {
      for (std::size_t i = 0; i < 2; ++i) {
        const double l = 0.05 + 0.04 * std::sin(0.003 * k + static_cast<double>(i));
        const double r = 0.05 - 0.03 * std::cos(0.005 * k);
        world.set_wheels(sc.robots[i].id, l, r, t);
        twist[i] = control::from_wheels(1.1 * l, 0.9 * r, half);
      }
    }
    world.set_wheels(99, 1.0, 1.0, t);  // no such robot: ignored
    // The reference: every robot stepped each millisecond while its last command is live (0.5 s).
    const bool live = t + dt - last_command_step * dt <= world.wheel_timeout_s + 1e-9;
    for (std::size_t i = 0; i < 2; ++i)
      if (live) reference[i] = integrate_unicycle(reference[i], twist[i], dt);
    world.advance_to(t + dt);
    for (const auto& f : world.frames_due(t + dt)) {  // a capture sees the lazily integrated poses
      ++frames;
      for (std::size_t i = 0; i < 2; ++i) {
        CHECK(f.truth.robots[i].x_m == doctest::Approx(reference[i].x_m).epsilon(1e-12));
        CHECK(f.truth.robots[i].y_m == doctest::Approx(reference[i].y_m).epsilon(1e-12));
      }
    }
    if (k % 97 == 0 || k == 2999) {
      for (std::size_t i = 0; i < 2; ++i) {
        CAPTURE(k);
        CHECK(std::abs(world.truth()[i].x_m - reference[i].x_m) < 1e-12);
        CHECK(std::abs(world.truth()[i].y_m - reference[i].y_m) < 1e-12);
        CHECK(std::abs(wrap_angle(world.truth()[i].heading_rad - reference[i].heading_rad)) < 1e-12);
      }
    }
  }
  CHECK(frames >= 85);  // 3 s at 30 Hz
  // Stopped since 1.5 s: the last 1.5 s moved nothing, and the reference did move before.
  CHECK((reference[0].position() - sc.robots[0].start.position()).norm() > 0.05);
  CHECK(world.twist(0).v_mps == 0.0);
}

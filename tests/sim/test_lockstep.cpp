// The lock-step simulator (issue 36): a client's messages in, simulated time advanced by the client, the same
// robot code as swarm-sim run (each robot's RobotApp and safety filter).
#include <doctest/doctest.h>

#include <cmath>

#include "jetswarm/sim/lockstep.hpp"

using namespace jetswarm;
using namespace jetswarm::sim;

namespace {

// Two robots 1 m apart on the x axis facing each other, a perfect camera (the default scenario's noise is 0).
Scenario head_on(double noise_xy_m = 0.0) {
  return parse_scenario(R"(
name = "lockstep head-on"
seed = 3
duration_s = 60.0
body_radius_m = 0.07
[camera]
noise_xy_m = )" + std::to_string(noise_xy_m) +
                            R"(
[[robots]]
id = 1
start = [1.0, 1.0, 0.0]
[[robots]]
id = 2
start = [2.0, 1.0, 180.0]
[leader]
id = 1
task = "goal"
goal_m = [1.0, 1.0]
speed_mps = 0.1
)",
                        "head_on");
}

bus::ExternalCmd external(std::vector<std::uint16_t> ids) {
  bus::ExternalCmd x;
  x.seq = 1;
  x.group = "ext";
  x.members = std::move(ids);
  return x;
}

bus::VelocityCmd both(std::uint64_t seq, double v) {
  return bus::VelocityCmd{
      0x5EED, seq, 0.02 * static_cast<double>(seq), bus::VelocityKind::unicycle, {{1, v, 0.0}, {2, v, 0.0}}};
}

double gap_m(const bus::Poses& truth) {
  return std::hypot(truth.robots[1].x_m - truth.robots[0].x_m, truth.robots[1].y_m - truth.robots[0].y_m);
}

}  // namespace

TEST_CASE("lockstep: a robot in the external task follows its steps, time advances by the client's periods") {
  Lockstep sim(head_on());
  auto out = sim.advance({external({1})}, 0.5);  // the first camera frames
  CHECK(out.time_s == doctest::Approx(0.5));
  std::optional<bus::RobotState> newest_1;  // a state goes out on a change or at its rate: not in every period
  for (std::uint64_t k = 1; k <= 100; ++k) {
    out = sim.advance(
        {bus::VelocityCmd{0x5EED, k, 0.02 * static_cast<double>(k), bus::VelocityKind::unicycle, {{1, 0.1, 0.0}}}},
        0.02);
    for (const auto& s : out.states)
      if (s.id == 1) newest_1 = s;
  }
  CHECK(out.time_s == doctest::Approx(2.5));
  REQUIRE(out.truth.robots.size() == 2);
  // 2 s at 0.1 m/s after a 0.1 s ramp, within the wheel model's error (uncalibrated sim board: a few %).
  CHECK(out.truth.robots[0].x_m - 1.0 == doctest::Approx(0.2).epsilon(0.15));
  CHECK(out.truth.robots[1].x_m == doctest::Approx(2.0).epsilon(1e-9));  // robot 2 not in the task: still
  REQUIRE(newest_1.has_value());
  CHECK(newest_1->mode == bus::Mode::external);
  CHECK(newest_1->v_mps == doctest::Approx(0.1).epsilon(0.05));
  REQUIRE(out.poses.has_value());
}

TEST_CASE("lockstep: two robots driven head-on at full speed never touch (0.07 m bodies), in the simulator") {
  Lockstep sim(head_on(0.005));
  auto out = sim.advance({external({1, 2})}, 0.5);
  double closest = gap_m(out.truth);
  for (std::uint64_t k = 1; k <= 250; ++k) {  // 5 s at 0.5 m/s each: far past each other if nothing stopped them
    out = sim.advance({both(k, 0.5)}, 0.02);
    closest = std::min(closest, gap_m(out.truth));
  }
  CHECK(closest >= 0.14);
  // Not merely stopped: the filter's deadlock recovery steers them aside and past each other.
  CHECK(out.truth.robots[0].x_m > out.truth.robots[1].x_m);
}

TEST_CASE("lockstep: the same seed and steps give the same run, bit for bit") {
  auto run = [] {
    Lockstep sim(head_on(0.005));
    auto out = sim.advance({external({1, 2})}, 0.3);
    for (std::uint64_t k = 1; k <= 50; ++k) out = sim.advance({both(k, 0.2)}, 0.02);
    return out.truth.robots;
  };
  const auto a = run();
  const auto b = run();
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].x_m == b[i].x_m);
    CHECK(a[i].heading_rad == b[i].heading_rad);
  }
}

TEST_CASE("lockstep: with no step the robots stop after the timeout, a message the robots refuse is reported") {
  Lockstep sim(head_on());
  (void)sim.advance({external({1})}, 0.5);
  for (std::uint64_t k = 1; k <= 25; ++k)
    (void)sim.advance(
        {bus::VelocityCmd{0x5EED, k, 0.02 * static_cast<double>(k), bus::VelocityKind::unicycle, {{1, 0.2, 0.0}}}},
        0.02);
  auto out = sim.advance({}, 0.5);
  bool waiting = false;
  for (const auto& s : out.states) waiting = waiting || (s.id == 1 && s.mode == bus::Mode::external_waiting);
  CHECK(waiting);
  const double x = out.truth.robots[0].x_m;
  out = sim.advance({}, 1.0);
  CHECK(out.truth.robots[0].x_m == doctest::Approx(x).epsilon(1e-6));
  std::vector<bool> refused;
  bus::GoalCmd bad{1, 1.0, 1.0, -1.0, ""};  // a negative speed: the robots' decoder refuses it
  (void)sim.advance({bus::Message(bad)}, 0.02, &refused);
  REQUIRE(refused.size() == 1);
  CHECK(refused[0]);
}

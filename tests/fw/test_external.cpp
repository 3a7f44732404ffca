// The external task (issue 36, docs/PROTOCOL.md 4c): a user's own controller's velocity steps, applied by RobotApp
// through the robot's safety filter and limits, on a simulated clock.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>

#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/test/bus.hpp"

using namespace jetswarm;
using namespace jetswarm::fw;

namespace {

constexpr std::uint64_t kSource = 0xC0FFEE;

bus::RobotPose at(int id, double x, double y, double heading) {
  bus::RobotPose r;
  r.id = static_cast<std::uint16_t>(id);
  r.x_m = x;
  r.y_m = y;
  r.heading_rad = heading;
  r.quality = 1.0;
  return r;
}

bus::Poses frame(double t, std::vector<bus::RobotPose> robots) {
  bus::Poses p;
  p.capture_time_s = t;
  p.robots = std::move(robots);
  return p;
}

bus::ExternalCmd external(std::uint64_t seq, std::vector<std::uint16_t> members, std::string group = "ext") {
  bus::ExternalCmd x;
  x.seq = seq;
  x.group = std::move(group);
  x.members = std::move(members);
  return x;
}

bus::VelocityCmd step_cmd(std::uint64_t seq, double stamp_s, std::vector<bus::VelocityEntry> entries,
                          bus::VelocityKind kind = bus::VelocityKind::unicycle, std::uint64_t source = kSource) {
  return bus::VelocityCmd{source, seq, stamp_s, kind, std::move(entries)};
}

void resume(RobotApp& app, double t) {
  app.on_message(test::engage(0, 0xB007), t);
  app.on_message(test::release(1, app.estop_latch().active()), t);
}

// Robot 1 released, its pose fresh at t0, in the external task of group "ext".
RobotApp external_robot(double t0) {
  RobotApp app(RobotAppConfig{});
  app.on_message(frame(t0, {at(1, 0, 0, 0)}), t0);
  resume(app, t0);
  app.on_message(external(7, {1}), t0);
  return app;
}

// Steps the app every 20 ms from t to t + duration with a fresh pose each step and, while `send`, a velocity
// step (v, w) for robot 1; returns the last step.
RobotApp::Step drive(RobotApp& app, double& t, double duration, double v, double w, std::uint64_t& seq,
                     bool send = true) {
  RobotApp::Step last;
  for (const double end = t + duration; t < end - 1e-9; t += 0.02) {
    app.on_message(frame(t, {at(1, 0, 0, 0)}), t);
    if (send) app.on_message(step_cmd(++seq, 100.0 + t, {{1, v, w}}), t);
    last = app.step(t);
  }
  return last;
}

}  // namespace

TEST_CASE("external task: entered by cmd/external (echoed), the robot applies its entry of cmd/velocity") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  const auto s = drive(app, t, 0.6, 0.2, 0.5, seq);
  CHECK(s.state.mode == bus::Mode::external);
  CHECK(s.state.echoed.external == 7);
  CHECK(s.state.group == std::optional<std::string>("ext"));
  CHECK(s.state.velocity_seq == seq);
  REQUIRE(s.state.command_age_s.has_value());
  CHECK(*s.state.command_age_s < 0.021);
  // Past the acceleration limits' ramp (1 m/s^2, 10 rad/s^2: 0.2 s and 0.05 s): what was asked.
  CHECK(s.output.nominal.v_mps == doctest::Approx(0.2).epsilon(1e-6));
  CHECK(s.output.nominal.w_radps == doctest::Approx(0.5).epsilon(1e-6));
  CHECK(s.state.v_mps > 0.15);
}

TEST_CASE("external task: the acceleration limit ramps a step from rest (1 m/s^2: 0.02 m/s per 20 ms step)") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  drive(app, t, 0.02, 0.4, 0.0, seq);  // the first step has no dt yet: it starts from rest
  const auto s = drive(app, t, 0.02, 0.4, 0.0, seq);
  CHECK(s.output.nominal.v_mps == doctest::Approx(0.02).epsilon(1e-6));
}

TEST_CASE("external task: no step within command_timeout_s (0.3 s) stops the robot, in its state") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  drive(app, t, 0.5, 0.2, 0.0, seq);
  const double last_step = t - 0.02;
  auto s = drive(app, t, 0.28, 0.0, 0.0, seq, false);
  CHECK(s.state.mode == bus::Mode::external);  // 0.26 s after the last step: still applying it
  double stopped_s = 0.0;
  for (int k = 0; k < 10 && s.state.mode == bus::Mode::external; ++k) {
    stopped_s = t - last_step;
    s = drive(app, t, 0.02, 0.0, 0.0, seq, false);
  }
  CHECK(stopped_s <= 0.35);
  CHECK(s.state.mode == bus::Mode::external_waiting);
  CHECK(s.state.v_mps == 0.0);
  CHECK(s.output.wheels.left_mps == 0.0);
  CHECK(s.output.wheels.right_mps == 0.0);
  std::printf(
      "FAULT_ROW|a user's script stops sending cmd/velocity (hung, killed, link lost)|the robot's own "
      "command timeout (0.3 s default; mode external_waiting), simulated clock, 50 Hz loop|%.3f s\n",
      stopped_s);
}

TEST_CASE("external task: a step not newer than the last of its source is dropped, a new source starts afresh") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  app.on_message(step_cmd(10, 50.0, {{1, 0.1, 0.0}}), t);
  app.on_message(step_cmd(9, 49.9, {{1, -0.3, 0.0}}), t);   // reordered: older
  app.on_message(step_cmd(10, 50.0, {{1, -0.3, 0.0}}), t);  // repeated
  CHECK(app.velocity_steps_dropped() == 2);
  auto s = app.step(t);
  CHECK(s.state.velocity_seq == 10);
  app.on_message(step_cmd(1, 7.0, {{1, 0.05, 0.0}}, bus::VelocityKind::unicycle, 0xBEEF), t + 0.02);
  s = app.step(t + 0.02);
  CHECK(app.velocity_steps_dropped() == 2);
  CHECK(s.state.velocity_seq == 1);
}

TEST_CASE("external task: a step delayed in a queue beyond the timeout (by its source's stamps) is dropped") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  // Stamps on the sender's clock (1000 s ahead); steps arrive 1 ms after they are sent.
  for (std::uint64_t k = 1; k <= 10; ++k)
    app.on_message(step_cmd(k, 1000.0 + t + 0.02 * static_cast<double>(k), {{1, 0.1, 0}}),
                   t + 0.02 * static_cast<double>(k) + 0.001);
  CHECK(app.velocity_steps_dropped() == 0);
  // Step 11, sent at 1000 + 1.22, arrives 0.5 s late.
  app.on_message(step_cmd(11, 1000.0 + t + 0.22, {{1, 0.3, 0}}), t + 0.72);
  CHECK(app.velocity_steps_dropped() == 1);
}

TEST_CASE("external task: single-integrator steps move the offset point (v = e . u, w = e_perp . u / l)") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  RobotApp::Step s;
  for (int k = 0; k < 30; ++k, t += 0.02) {
    app.on_message(frame(t, {at(1, 0, 0, kPi / 2)}), t);  // facing +y
    app.on_message(step_cmd(++seq, t, {{1, 0.0, 0.1}}, bus::VelocityKind::single_integrator), t);
    s = app.step(t);
  }
  CHECK(s.output.nominal.v_mps == doctest::Approx(0.1).epsilon(1e-6));  // along the heading
  CHECK(s.output.nominal.w_radps == doctest::Approx(0.0).epsilon(1e-9));
  app.on_message(frame(t, {at(1, 0, 0, 0)}), t);  // facing +x, asked +y: a pure turn at vy / l = 2 rad/s
  for (int k = 0; k < 30; ++k, t += 0.02) {
    app.on_message(frame(t, {at(1, 0, 0, 0)}), t);
    app.on_message(step_cmd(++seq, t, {{1, 0.0, 0.1}}, bus::VelocityKind::single_integrator), t);
    s = app.step(t);
  }
  CHECK(std::abs(s.output.nominal.v_mps) < 1e-9);
  CHECK(s.output.nominal.w_radps == doctest::Approx(0.1 / 0.05).epsilon(1e-6));
}

TEST_CASE("external task: the e-stop wins over a flood of steps, ends the task, and its replay does not restart it") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  drive(app, t, 0.4, 0.3, 0.0, seq);
  app.on_message(test::engage(5, 0xE570), t);
  const double engaged_s = t;
  auto s = drive(app, t, 0.02, 0.3, 0.0, seq);  // the script floods on
  CHECK(s.output.wheels.left_mps == 0.0);
  std::printf(
      "FAULT_ROW|e-stop engaged while a user's script floods cmd/velocity|the latch, at the next control step (the "
      "external task ends), simulated clock|%.3f s\n",
      t - 0.02 - engaged_s);
  s = drive(app, t, 0.2, 0.3, 0.0, seq);
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.left_mps == 0.0);
  CHECK(s.output.wheels.right_mps == 0.0);
  app.on_message(test::release(6, app.estop_latch().active()), t);
  app.on_message(external(7, {1}), t);  // the broker's replay of the latched word
  s = drive(app, t, 0.2, 0.3, 0.0, seq);
  CHECK(s.state.mode == bus::Mode::idle);
  CHECK(s.output.wheels.left_mps == 0.0);
  app.on_message(external(8, {1}), t);  // the script asks again after the resume
  s = drive(app, t, 0.4, 0.3, 0.0, seq);
  CHECK(s.state.mode == bus::Mode::external);
  CHECK(s.state.echoed.external == 8);
}

TEST_CASE("external task: not entered (nor echoed) while e-stopped: a restarted robot hearing the latched word") {
  RobotApp app(RobotAppConfig{});
  app.on_message(frame(1.0, {at(1, 0, 0, 0)}), 1.0);
  app.on_message(external(7, {1}), 1.0);
  resume(app, 1.0);
  app.on_message(step_cmd(1, 1.0, {{1, 0.3, 0.0}}), 1.02);
  app.on_message(frame(1.02, {at(1, 0, 0, 0)}), 1.02);
  const auto s = app.step(1.02);
  CHECK(s.state.echoed.external == 0);
  CHECK(s.state.mode == bus::Mode::idle);
  CHECK(s.output.wheels.left_mps == 0.0);
}

TEST_CASE("external task: a cmd/goal or cmd/formation of the group ends it, another group's does not") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  app.on_message(bus::GoalCmd{3, 2.0, 0.0, 0.1, "other"}, t);
  CHECK(drive(app, t, 0.1, 0.1, 0.0, seq).state.mode == bus::Mode::external);
  bus::FormationCmd f;
  f.seq = 4;
  f.leader_id = 1;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.group = "ext";
  app.on_message(f, t);
  const auto s = drive(app, t, 0.1, 0.1, 0.0, seq);
  CHECK(s.state.mode != bus::Mode::external);
  CHECK(s.state.velocity_seq == 0);
  CHECK(!s.state.command_age_s.has_value());
}

TEST_CASE("external task: a step's entry for another robot, or a step outside the task, moves nothing") {
  double t = 1.0;
  RobotApp app = external_robot(t);
  std::uint64_t seq = 0;
  RobotApp::Step s;
  for (int k = 0; k < 10; ++k, t += 0.02) {
    app.on_message(frame(t, {at(1, 0, 0, 0)}), t);
    app.on_message(step_cmd(++seq, t, {{2, 0.3, 0.0}}), t);
    s = app.step(t);
  }
  CHECK(s.state.mode == bus::Mode::external_waiting);
  RobotApp idle(RobotAppConfig{});
  idle.on_message(frame(1.0, {at(1, 0, 0, 0)}), 1.0);
  resume(idle, 1.0);
  idle.on_message(step_cmd(1, 1.0, {{1, 0.3, 0.0}}), 1.0);
  CHECK(idle.step(1.02).output.wheels.left_mps == 0.0);
}

TEST_CASE("external task: two robots driven head-on at full speed are kept apart by the safety filter") {
  // Both hosts see both poses; each integrates its own applied twist into the next frame (a perfect camera).
  RobotAppConfig c1;
  c1.id = 1;
  RobotAppConfig c2;
  c2.id = 2;
  RobotApp a(c1);
  RobotApp b(c2);
  double x1 = -0.5;
  double x2 = 0.5;
  double t = 1.0;
  for (RobotApp* app : {&a, &b}) {
    app->on_message(frame(t, {at(1, x1, 0, 0), at(2, x2, 0, kPi)}), t);
    resume(*app, t);
    app->on_message(external(1, {1, 2}), t);
  }
  double closest = x2 - x1;
  std::uint64_t seq = 0;
  for (int k = 0; k < 200; ++k, t += 0.02) {
    const auto f = frame(t, {at(1, x1, 0, 0), at(2, x2, 0, kPi)});
    const auto v = step_cmd(++seq, t, {{1, 0.5, 0.0}, {2, 0.5, 0.0}});
    double v1 = 0.0;
    double v2 = 0.0;
    for (RobotApp* app : {&a, &b}) {
      app->on_message(f, t);
      app->on_message(v, t);
      const auto s = app->step(t);
      (app == &a ? v1 : v2) = s.state.v_mps;
      if (app == &a)
        b.on_message(s.state, t);
      else
        a.on_message(s.state, t);
    }
    x1 += v1 * 0.02;
    x2 -= v2 * 0.02;
    closest = std::min(closest, x2 - x1);
  }
  CHECK(closest >= 0.14);  // two 0.07 m bodies
  CHECK(a.controller().external());
}

// RobotApp: the firmware's control core between bus messages and wheels, on a simulated clock.
#include <doctest/doctest.h>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "jetswarm/config.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/fw/run.hpp"
#include "jetswarm/model/formation_command.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/temp_dir.hpp"

using namespace jetswarm;
using namespace jetswarm::fw;

namespace {

bus::Poses poses_at(double capture_s, std::vector<bus::RobotPose> robots) {
  bus::Poses p;
  p.capture_time_s = capture_s;
  p.robots = std::move(robots);
  return p;
}

bus::RobotPose pose(int id, double x, double y, double th) {
  bus::RobotPose r;
  r.id = static_cast<std::uint16_t>(id);
  r.x_m = x;
  r.y_m = y;
  r.heading_rad = th;
  r.quality = 1.0;
  return r;
}

bus::FormationCmd column(int leader, std::uint64_t seq) {
  bus::FormationCmd f;
  f.seq = seq;
  f.leader_id = static_cast<std::uint16_t>(leader);
  f.preset = "column";
  f.spacing_m = 0.3;
  return f;
}

// What a started robot hears from a broker that just started (its latched power-up engage), then an
// operator's resume naming every engage in force, the robot's own start engage among them.
void resume(RobotApp& app, double t) {
  app.on_message(test::engage(0, 0xB007), t);
  app.on_message(test::release(1, app.estop_latch().active()), t);
}

// Robot 1 alone as leader, a goal 1 m ahead, the e-stop released: it drives.
RobotApp driving_leader(double t0) {
  RobotApp app(RobotAppConfig{});
  app.on_message(poses_at(t0, {pose(1, 0, 0, 0)}), t0);
  app.on_message(column(1, 1), t0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, t0);
  resume(app, t0);
  return app;
}

}  // namespace

TEST_CASE("at power-on the e-stop is engaged: nothing moves until an explicit resume") {
  RobotApp app(RobotAppConfig{});
  app.on_message(poses_at(0.0, {pose(1, 0, 0, 0)}), 0.0);
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  const auto s = app.step(0.01);
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.left_mps == 0.0);
  resume(app, 0.02);
  CHECK(app.step(0.03).output.wheels.left_mps > 0.0);
}

TEST_CASE("the e-stop is latched: a new formation or goal does not clear it, only a resume does") {
  RobotApp app = driving_leader(0.0);
  app.on_message(test::engage(2, 0xE2), 0.1);
  app.on_message(poses_at(0.1, {pose(1, 0, 0, 0)}), 0.1);
  app.on_message(column(1, 2), 0.1);
  app.on_message(bus::GoalCmd{2, 2.0, 0.0, 0.1}, 0.1);
  auto s = app.step(0.12);
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.right_mps == 0.0);
  CHECK(s.state.echoed.estop == 2);
  app.on_message(test::release(3, {0xE2}), 0.13);
  s = app.step(0.14);
  CHECK(s.state.mode == bus::Mode::going_to_goal);
  CHECK(s.output.wheels.right_mps > 0.0);
}

TEST_CASE("the wheels stop within one control period of the pose passing its stale limit (simulated clock)") {
  RobotApp app = driving_leader(0.0);
  const double limit = RobotAppConfig{}.control.robot.pose_timeout_s;
  std::optional<double> stopped_at;
  for (int k = 1; k <= 50; ++k) {  // 50 Hz, no new pose after t = 0
    const double t = 0.02 * k;
    const auto s = app.step(t);
    if (t <= limit - 1e-9) CHECK(s.output.wheels.left_mps > 0.0);
    if (!stopped_at && s.output.wheels.left_mps == 0.0 && s.output.wheels.right_mps == 0.0) stopped_at = t;
  }
  REQUIRE(stopped_at.has_value());
  CHECK(*stopped_at - limit <= 0.02 + 1e-9);  // well inside the 200 ms the issue allows
}

TEST_CASE("capture stamps from a camera PC whose clock is 1234.5 s ahead: the estimated offset keeps it live") {
  RobotAppConfig cfg;
  cfg.clock = ClockSync::Mode::estimate;
  RobotApp app(cfg);
  const double offset = 1234.5;
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  resume(app, 0.0);
  for (int k = 0; k < 30; ++k) {
    const double now = 0.033 * k;
    app.on_message(poses_at(now + offset - 0.005, {pose(1, 0, 0, 0)}), now);  // 5 ms in flight
    const auto s = app.step(now + 0.001);
    CHECK(s.state.mode == bus::Mode::going_to_goal);
    CHECK(s.state.pose_age_s < 0.05);
  }
  // The same stream read as if the clocks were shared is a pose from the future: not trusted, stopped.
  RobotApp shared(RobotAppConfig{});
  shared.on_message(column(1, 1), 0.0);
  resume(shared, 0.0);
  shared.on_message(poses_at(offset, {pose(1, 0, 0, 0)}), 0.0);
  CHECK(shared.step(0.01).state.mode == bus::Mode::stale);
}

TEST_CASE("a formation change switches the role without a restart, and the state echoes its seq") {
  RobotAppConfig cfg;
  cfg.id = 2;
  RobotApp app(cfg);
  app.on_message(poses_at(0.0, {pose(1, 0, 0, 0), pose(2, -0.4, 0, 0)}), 0.0);
  resume(app, 0.0);
  app.on_message(column(1, 7), 0.0);
  CHECK(app.controller().is_follower());
  auto s = app.step(0.01);
  CHECK(s.state.echoed.formation == 7);
  app.on_message(column(2, 8), 0.02);  // robot 2 now leads
  CHECK(app.controller().is_leader());
  s = app.step(0.03);
  CHECK(s.state.echoed.formation == 8);
}

TEST_CASE("a formation that does not apply is refused, the old one kept, and the reason published") {
  RobotApp app = driving_leader(0.0);
  bus::FormationCmd bad;
  bad.seq = 9;
  bad.leader_id = 1;
  bad.preset = "hexagon";
  bad.spacing_m = 0.3;
  app.on_message(bad, 0.01);
  const auto s = app.step(0.02);
  CHECK(s.state.echoed.formation == 1);
  CHECK(s.state.last_error.find("hexagon") != std::string::npos);
  CHECK(s.output.wheels.left_mps > 0.0);  // still driving under the old formation
}

TEST_CASE("an own-pose jump larger than the robot can move is rejected, a persistent one is accepted") {
  RobotApp app = driving_leader(0.0);
  app.on_message(poses_at(0.033, {pose(1, 3.0, 0, 0)}), 0.033);  // 3 m in 33 ms
  CHECK(app.rejected_pose_jumps() == 1);
  CHECK(app.step(0.04).state.pose.x_m < 0.1);
  app.on_message(poses_at(0.066, {pose(1, 3.0, 0, 0)}), 0.066);
  app.on_message(poses_at(0.099, {pose(1, 3.0, 0, 0)}), 0.099);
  CHECK(app.step(0.1).state.pose.x_m == doctest::Approx(3.0).epsilon(0.01));
}

TEST_CASE(
    "another robot's pose jump is refused as the own one is (at twice the top speed), a persistent one accepted") {
  RobotAppConfig c;
  c.id = 2;  // robot 2 follows robot 1 in a column, 0.3 m behind it
  RobotApp app(c);
  const auto both = [](double t, double leader_y) {
    return poses_at(t, {pose(1, 0.0, leader_y, 0), pose(2, -0.3, 0, 0)});
  };
  app.on_message(both(0.0, 0.0), 0.0);
  bus::FormationCmd f = column(1, 1);
  f.members = {2};
  app.on_message(f, 0.0);
  resume(app, 0.0);
  REQUIRE(app.controller().is_follower());
  const double twice_top = 2.0 * c.control.robot.max_wheel_speed_mps;
  app.on_message(both(0.033, twice_top * 0.033 + 0.02), 0.033);  // within 2 v dt + 3 sigma: taken
  CHECK(app.rejected_neighbour_jumps() == 0);
  app.on_message(both(0.066, 1.0), 0.066);  // the leader 1 m aside in 33 ms: one wrong frame
  CHECK(app.rejected_neighbour_jumps() == 1);
  CHECK(app.rejected_pose_jumps() == 0);
  // Steps at 50 Hz until the next frame: how long the follower turned hard (above 0.5 rad/s) after it.
  double turned_s = 0.0;
  for (double t = 0.07; t < 0.099; t += 0.02)
    if (std::abs(app.step(t).output.wheels.applied.w_radps) > 0.5) turned_s += 0.02;
  CHECK(turned_s == 0.0);
  std::printf(
      "FAULT_ROW|one camera frame showing another robot 1 m aside (a follower's leader)|nothing should: every "
      "robot's jump gate refuses other robots' jumps too (beyond twice its top speed x dt + 3 sigma; real after "
      "three frames); time the follower turned hard towards it|%.3f s\n",
      turned_s);
  app.on_message(both(0.099, 1.0), 0.099);
  app.on_message(both(0.132, 1.0), 0.132);  // seen three times: real
  CHECK(app.rejected_neighbour_jumps() == 2);
}

TEST_CASE("the state is published when it changes and at least at 10 Hz") {
  RobotApp app(RobotAppConfig{});  // e-stopped, no pose: nothing changes
  int published = 0;
  for (int k = 0; k < 100; ++k) published += app.step(0.02 * k).publish_state ? 1 : 0;  // 2 s
  CHECK(published >= 20);
  CHECK(published <= 21);
}

TEST_CASE("a twist that changes at every step is published at state_max_rate_hz, a mode change at once") {
  RobotApp app = driving_leader(0.0);
  // A leader driving to its goal, a pose and a step every 20 ms, its heading jittering as under camera noise:
  // its applied twist changes at each step.
  int published = 0, twist_changes = 0;
  double last_v = -1.0;             // the last step's w
  for (int k = 1; k <= 100; ++k) {  // 2 s
    const double t = 0.02 * k;
    app.on_message(poses_at(t, {pose(1, 0.1 * t, 0, k % 2 ? 0.02 : -0.02)}), t);
    const auto s = app.step(t);
    if (s.state.w_radps != last_v) ++twist_changes;
    last_v = s.state.w_radps;
    published += s.publish_state ? 1 : 0;
  }
  CHECK(twist_changes >= 90);
  // At most 20 Hz over 2 s (every third 20 ms step: 16.7 Hz), not at every change; at least state_min_rate_hz.
  CHECK(published >= 30);
  CHECK(published <= 41);
  // The e-stop: the next step's state goes out whatever the rate.
  app.on_message(test::engage(5, 0xE5), 2.005);
  const auto stopped = app.step(2.01);
  CHECK(stopped.state.mode == bus::Mode::estop);
  CHECK(stopped.publish_state);
}

TEST_CASE("a robot config with a bad value is refused with the key named") {
  const jetswarm::test::TempDir dir{"jetswarm-fw-cfg"};
  const auto path = (dir.path / "robot.toml").string();
  std::ofstream(path) << "[robot]\nid = 3\n[control]\nrate_hz = -50\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("control.rate_hz: must be > 0"), ConfigError);
  std::ofstream(path) << "[robot]\nid = 3\nclock = \"gps\"\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("robot.clock"), ConfigError);
  std::ofstream(path) << "[robot]\nid = 3\n[board]\ntype = \"sim\"\n[bus]\nfrontend = \"tcp://127.0.0.1:7000\"\n";
  const RunConfig ok = load_run_config(path);
  CHECK(ok.app.id == 3);
  CHECK(ok.board.kind == BoardKind::sim);
  CHECK(ok.frontend == "tcp://127.0.0.1:7000");
}

TEST_CASE("the state carries the safety filter's deadlock counter, and it survives the wire") {
  RobotApp app = driving_leader(0.0);
  const auto s = app.step(0.02);
  CHECK(s.state.deadlock_recoveries == 0);
  bus::RobotState st = s.state;
  st.deadlock_recoveries = 3;
  const auto buf = bus::encode(st);
  const auto back = bus::decode<bus::RobotState>(bus::Bytes(buf.data(), buf.size()));
  REQUIRE(back.ok());
  CHECK(back.value().deadlock_recoveries == 3);
}

// issue 13 item 4: one pose stamped 1 h in the future made the offset estimate (the window's minimum)
// 1 h off, so every pose looked 1 h old and the robot stopped for the whole 10 s window.
TEST_CASE(
    "clock outlier: poses stamped 1 h in the future and 1 h in the past stop the robot for less than one stale limit") {
  RobotAppConfig cfg;
  cfg.clock = ClockSync::Mode::estimate;
  const double camera_ahead = 1234.5;
  RobotApp app(cfg);
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  resume(app, 0.0);
  app.on_message(poses_at(camera_ahead - 0.005, {pose(1, 0, 0, 0)}), 0.0);
  const double limit = cfg.control.robot.pose_timeout_s;
  double stale_since = -1.0;
  double longest_stale = 0.0;
  int frame = 0;
  for (int k = 1; k <= 250; ++k) {  // 5 s at 50 Hz, a camera frame every 33 ms, 5 ms in flight
    const double now = 0.02 * k;
    while (0.033 * (frame + 1) <= now) {
      ++frame;
      const double t_frame = 0.033 * frame;
      double stamp = t_frame + camera_ahead - 0.005;
      if (frame == 30) stamp += 3600.0;  // 1 h in the future
      if (frame == 90) stamp -= 3600.0;  // 1 h in the past
      app.on_message(poses_at(stamp, {pose(1, 0, 0, 0)}), t_frame);
    }
    const auto s = app.step(now);
    const bool stopped = s.output.wheels.left_mps == 0.0 && s.output.wheels.right_mps == 0.0;
    if (stopped && stale_since < 0) stale_since = now;
    if (!stopped && stale_since >= 0) stale_since = -1.0;
    if (stale_since >= 0) longest_stale = std::max(longest_stale, now - stale_since + 0.02);
  }
  MESSAGE("longest stop " << longest_stale << " s");
  CHECK(longest_stale < limit);
  std::printf(
      "FAULT_ROW|clock outlier (one pose stamped 1 h ahead, one 1 h behind; clock = estimate)|nothing "
      "should: the offset median refuses both poses (longest stop)|%.3f s\n",
      longest_stale);
}

// issue 30 item 5: two cameras' sightings 0.5 m apart were blended into a pose neither saw, with no warning.
TEST_CASE("two cameras 0.5 m apart on one robot are gated, counted and not blended: the robot drives on camera 0's") {
  RobotApp app(RobotAppConfig{});
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  resume(app, 0.0);
  app.on_message(poses_at(-0.005, {pose(1, 0, 0, 0)}), 0.0);  // a pose before the first step: no start-up stop
  double stopped_since = -1.0, longest_stop = 0.0, worst_y = 0.0;
  int frame = 0;
  for (int k = 1; k <= 150; ++k) {  // 3 s at 50 Hz; each camera a frame every 33 ms, camera 1's 13 ms later
    const double now = 0.02 * k;
    while (0.033 * (frame + 1) <= now) {
      ++frame;
      const double t = 0.033 * frame;
      auto cam0 = poses_at(t - 0.005, {pose(1, 0, 0, 0)});
      auto cam1 = poses_at(t + 0.008, {pose(1, 0, 0.5, 0)});  // its calibration 0.5 m off in y
      cam1.camera_id = 1;
      app.on_message(cam0, t);
      app.on_message(cam1, t + 0.013);
    }
    const auto s = app.step(now);
    worst_y = std::max(worst_y, std::abs(s.state.pose.y_m));
    const bool stopped = s.output.wheels.left_mps == 0.0 && s.output.wheels.right_mps == 0.0;
    if (stopped && stopped_since < 0) stopped_since = now;
    if (!stopped) stopped_since = -1.0;
    if (stopped_since >= 0) longest_stop = std::max(longest_stop, now - stopped_since + 0.02);
  }
  CHECK(worst_y < 0.01);  // camera 0's pose (predicted 40 ms at most, heading 0): the mean was 0.25 m off
  CHECK_FALSE(app.camera_disagreements().contains(0));
  REQUIRE(app.camera_disagreements().contains(1));
  CHECK(app.camera_disagreements().at(1) >= 80);  // each of camera 1's ~90 frames once
  CHECK(longest_stop < 0.1);                      // driving on: a refused sighting is not a stale pose
  std::printf(
      "FAULT_ROW|two cameras 0.5 m apart on one robot (driving)|nothing should: the sighting that agrees with the "
      "last fused pose is used, the other refused and counted (longest stop)|%.3f s\n",
      longest_stop);
}

TEST_CASE("clock offset: a real clock step (the camera PC restarted) is followed once the median agrees") {
  ClockSync c(ClockSync::Mode::estimate);
  for (int k = 0; k < 30; ++k) CHECK(c.observe(100.0 + 0.033 * k, 0.033 * k + 0.005));
  REQUIRE(c.offset_s().has_value());
  CHECK(*c.offset_s() == doctest::Approx(-100.0 + 0.005));
  int refused = 0;
  for (int k = 30; k < 60; ++k) refused += c.observe(5.0 + 0.033 * k, 0.033 * k + 0.005) ? 0 : 1;
  CHECK(refused <= static_cast<int>(ClockSync::kMedianSamples / 2) + 1);
  CHECK(*c.offset_s() == doctest::Approx(-5.0 + 0.005));
}

// issue 13 item 11: a restarted robot drove off on the broker's latched release 0.14 s after it started.
TEST_CASE("restarted robot: a latched release of another engage does not release it, a resume naming it does") {
  RobotAppConfig cfg;
  cfg.start_engage = 0x5EED;
  RobotApp app(cfg);
  app.on_message(poses_at(0.0, {pose(1, 0, 0, 0)}), 0.0);
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  app.on_message(bus::EstopCmd{5000, {}, {0xE1}}, 0.0);        // the broker's replay: E1 released before we started
  app.on_message(bus::EstopCmd{5000, {}, {0xE1}}, 0.1);        // replayed again (another subscription)
  app.on_message(bus::EstopCmd{5001, {}, {0xE1, 0xE0}}, 0.2);  // a broker restarted within its resume window
  app.on_message(poses_at(0.2, {pose(1, 0, 0, 0)}), 0.2);
  auto s = app.step(0.21);
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.left_mps == 0.0);
  CHECK(s.state.estop_engages == std::vector<bus::EngageId>{0x5EED});  // what a resume must name
  app.on_message(test::release(9000, {0x5EED}), 0.3);                  // an operator's resume, naming what it saw
  s = app.step(0.31);
  CHECK(s.state.mode == bus::Mode::going_to_goal);
  CHECK(s.state.echoed.estop == 9000);
  CHECK(s.state.estop_engages.empty());
}

TEST_CASE("broker blip: a driving robot keeps driving, an e-stopped one stays stopped") {
  RobotApp driving = driving_leader(0.0);
  driving.on_message(bus::EstopCmd{2, {}, {0xB007}}, 0.1);     // the restarted broker's word
  driving.on_message(poses_at(0.1, {pose(1, 0, 0, 0)}), 0.1);  // poses flow again
  CHECK(driving.step(0.11).state.mode == bus::Mode::going_to_goal);
  RobotApp stopped = driving_leader(0.0);
  stopped.on_message(test::engage(7, 0xE7), 0.05);
  stopped.on_message(bus::EstopCmd{8, {0xE7}, {0xB007}}, 0.1);  // the restarted broker's word
  stopped.on_message(poses_at(0.1, {pose(1, 0, 0, 0)}), 0.1);
  CHECK(stopped.step(0.11).state.mode == bus::Mode::estop);
}

// issue 30: robots dropped a re-sent engage as a duplicate, and released on any release after an engage.
TEST_CASE("e-stop order: an engage holds against every release that does not name it, in any order") {
  RobotApp app = driving_leader(0.0);
  app.on_message(test::engage(10, 0xA1), 0.1);            // operator 1 (clock right)
  app.on_message(test::release(5, {0xB007, 0xE0}), 0.2);  // an older resume (a clock 1 h behind: seq smaller)
  app.on_message(test::release(99999999, {0xE9}), 0.3);   // a resume of another engage (a seq far larger)
  app.on_message(poses_at(0.3, {pose(1, 0, 0, 0)}), 0.3);
  CHECK(app.step(0.31).state.mode == bus::Mode::estop);
  app.on_message(test::release(11, {0xA1}), 0.4);  // names it: released
  app.on_message(poses_at(0.4, {pose(1, 0, 0, 0)}), 0.4);
  CHECK(app.step(0.41).state.mode == bus::Mode::going_to_goal);
  app.on_message(test::engage(10, 0xA1), 0.5);  // the released engage again (a stale broker): still released
  CHECK(app.step(0.51).state.mode == bus::Mode::going_to_goal);
  app.on_message(test::engage(12, 0xA2), 0.6);  // a new engage, then the same word again: never dropped
  app.on_message(test::engage(12, 0xA2), 0.6);
  CHECK(app.step(0.61).state.mode == bus::Mode::estop);
}

// issue 13 item 10: a robot remembered every id ever seen in a pose, so one stray id (a misread
// marker) took a slot in every preset until a restart: robot 4 would follow the phantom 3 and stop.
TEST_CASE("stray robot id: forgotten after forget_robot_s without poses, presets use the robots still seen") {
  RobotAppConfig cfg;
  cfg.id = 4;
  RobotApp app(cfg);
  app.on_message(poses_at(0.0, {pose(1, 0, 0, 0), pose(3, 5, 5, 0), pose(4, -0.3, 0, 0)}), 0.0);
  CHECK(app.known_robots() == std::vector<int>{1, 3, 4});
  app.on_message(bus::RobotState{}, 0.0);  // a state from robot 0, which no pose names
  const double forget = cfg.control.forget_robot_s;
  for (double t = 0.1; t < forget + 1.0; t += 0.1)
    app.on_message(poses_at(t, {pose(1, 0, 0, 0), pose(4, -0.3, 0, 0)}), t);
  CHECK(app.known_robots() == std::vector<int>{1, 4});
  app.on_message(column(1, 5), forget + 1.0);
  const auto s = app.step(forget + 1.0);
  CHECK(s.state.echoed.formation == 5);
  CHECK(s.state.last_error.empty());
  CHECK(app.controller().is_follower());
  // The column over {1, 4}: robot 4 follows robot 1 (over {1, 3, 4} it would follow the phantom 3).
  const auto f = model::to_formation(column(1, 5), app.known_robots(), cfg.control.robot.offset_d_m);
  REQUIRE(f.ok());
  REQUIRE(f->followers.size() == 1);
  CHECK(f->followers[0].leaders() == std::vector<int>{1});
}

// issue 13 item 13: a [formation] table with unknown keys was accepted (nothing reads it), and
// pose_timeout_s = 1e300 switched the stale stop off.
TEST_CASE("robot config: a [formation] table, an uncapped timeout and NaN are refused naming file and key") {
  const jetswarm::test::TempDir dir{"jetswarm-fw-cfg13"};
  const auto path = (dir.path / "robot.toml").string();
  std::ofstream(path) << "[robot]\nid = 3\n[formation]\npreset = \"wedge\"\nspacingg = 0.3\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("robot.toml:3:1: formation: unknown key"), ConfigError);
  for (const char* key : {"pose_timeout_s", "leader_timeout_s", "watchdog_s", "max_prediction_s"}) {
    std::ofstream(path) << "[robot]\nid = 3\n[control]\n" << key << " = 1e300\n";
    const std::string expected = std::string("control.") + key + ": must be at most 2";
    CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains(expected.c_str()), ConfigError);
    std::ofstream(path) << "[robot]\nid = 3\n[control]\n" << key << " = nan\n";
    CHECK_THROWS_AS(load_run_config(path), ConfigError);
  }
  std::ofstream(path) << "[robot]\nid = 3\n[control]\npose_timeout_s = 2.0\nforget_robot_s = 30\n";
  const RunConfig ok = load_run_config(path);
  CHECK(ok.app.control.robot.pose_timeout_s == 2.0);
  CHECK(ok.app.control.forget_robot_s == 30.0);
}

// issue 30 item 8: max_wheel_speed_mps = 1e6 was accepted.
TEST_CASE("robot config: max_wheel_speed_mps = 1e6 was accepted: above 2 m/s it is refused naming the key") {
  const jetswarm::test::TempDir dir{"jetswarm-fw-cfg30"};
  const auto path = (dir.path / "robot.toml").string();
  for (const char* value : {"1e6", "2.01", "nan"}) {
    std::ofstream(path) << "[robot]\nid = 3\n[control]\nmax_wheel_speed_mps = " << value << "\n";
    CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("control.max_wheel_speed_mps"), ConfigError);
  }
  std::ofstream(path) << "[robot]\nid = 3\n[control]\nmax_wheel_speed_mps = 2.0\n";
  CHECK(load_run_config(path).app.control.robot.max_wheel_speed_mps == 2.0);
}

// issue 30 item 4a: a latched list of 10 000 far-away circles dropped a leader to 1.8 steps a second (the
// limit cycle merged every circle at every step); under --supervise the loop was killed.
TEST_CASE(
    "10 000 far-away obstacle circles slowed a leader: they are culled once per list, each step sees the near one") {
  RobotApp app = driving_leader(0.0);
  constexpr int kCameras = 40;  // 40 lists of 250: each within bus::kMaxObstacles, 10 000 in all
  for (int cam = 0; cam < kCameras; ++cam) {
    bus::Obstacles o{0.0, {}, static_cast<std::uint16_t>(cam)};
    for (int i = 0; i < 250; ++i) o.circles.push_back({20.0 + 0.1 * i, 10.0 + cam, 0.05});  // 20-45 m away
    if (cam == 0) o.circles.push_back({0.5, 1.0, 0.1});  // one near, 1 m beside the path to the goal
    app.on_message(o, 0.0);
  }
  const auto t0 = std::chrono::steady_clock::now();
  int moving = 0;
  constexpr int kSteps = 150;  // 3 s at 50 Hz, poses at 25 Hz along the path
  for (int k = 1; k <= kSteps; ++k) {
    const double t = 0.02 * k;
    if (k % 2 == 0) app.on_message(poses_at(t, {pose(1, 0.1 * t, 0, 0)}), t);
    const auto s = app.step(t);
    if (s.state.mode == bus::Mode::going_to_goal && s.output.wheels.left_mps > 0.0) ++moving;
    REQUIRE(app.obstacles_in_use() == 1);  // the per-step work: the near circle, not 10 001
  }
  const double per_step_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / kSteps;
  CHECK(moving == kSteps);  // a wheel command at every step: the leader keeps its rate and its goal
  // One cull when the lists came (the first step); the robot moves 0.3 m, less than a recull's distance.
  CHECK(app.obstacle_culls() == 1);
  MESSAGE("10 001 circles in 40 lists: " << per_step_ms << " ms a step (wall, informational)");
}

TEST_CASE("an obstacle list of 10 000 circles handed in decoded is refused with last_error, the last list kept") {
  RobotApp app = driving_leader(0.0);
  app.on_message(bus::Obstacles{0.0, {{0.5, 1.0, 0.1}}, 2}, 0.0);
  bus::Obstacles huge{1.0, {}, 2};
  for (int i = 0; i < 10000; ++i) huge.circles.push_back({20.0 + 0.01 * i, 10.0, 0.05});
  app.on_message(huge, 0.01);
  auto s = app.step(0.02);
  CHECK(s.state.last_error == "obstacles of camera 2 refused: 10000 circles, at most 256");
  CHECK(app.obstacles_in_use() == 1);  // camera 2's last valid list
  CHECK(s.output.wheels.left_mps > 0.0);
  app.on_message(bus::Obstacles{2.0, {}, 2}, 0.03);  // a valid list clears the fault (and the obstacles)
  s = app.step(0.04);
  CHECK(s.state.last_error.empty());
  CHECK(app.obstacles_in_use() == 0);
}

TEST_CASE("obstacles are culled again once the robot has moved kObstacleRecull_m: one ahead comes into use") {
  RobotApp app = driving_leader(0.0);
  app.on_message(bus::Obstacles{0.0, {{6.0, 1.0, 0.1}}, 0}, 0.0);  // beyond reach from the start
  app.step(0.01);
  CHECK(app.obstacles_in_use() == 0);
  double x = 0.0;
  for (int k = 1; k <= 60 && app.obstacles_in_use() == 0; ++k) {  // carried along x at 0.4 m/s (the pose gate's)
    x = 0.1 * k;
    app.on_message(poses_at(0.25 * k, {pose(1, x, 0, 0)}), 0.25 * k);
    app.step(0.25 * k);
  }
  CHECK(app.obstacles_in_use() == 1);
  CHECK(x < 6.0 - 0.1 - 2.0);  // in use before its edge is within the look-ahead (2 m)
  CHECK(app.obstacle_culls() <= 1 + static_cast<std::uint64_t>(x / RobotApp::kObstacleRecull_m));
}

TEST_CASE("last_error is cleared when the fault clears: a refused formation, then one that applies") {
  RobotApp app = driving_leader(0.0);
  bus::FormationCmd bad = column(1, 9);
  bad.preset = "hexagon";
  app.on_message(bad, 0.01);
  CHECK(app.step(0.02).state.last_error.find("hexagon") != std::string::npos);
  app.set_error("i2c", "i2c bus 1: EREMOTEIO");
  CHECK(app.step(0.03).state.last_error.find("EREMOTEIO") != std::string::npos);
  app.on_message(column(1, 10), 0.04);
  auto s = app.step(0.05);
  CHECK(s.state.echoed.formation == 10);
  CHECK(s.state.last_error == "i2c bus 1: EREMOTEIO");
  app.clear_error("i2c");
  CHECK(app.step(0.06).state.last_error.empty());
}

// issue 14 item 3: a robot's [safety] safety_distance_m was not checked against its bodies (a scenario's was).
TEST_CASE(
    "robot config: a safety distance below two bodies is refused, and without one it is derived from the bodies") {
  const jetswarm::test::TempDir dir{"jetswarm-fw-cfg14"};
  const auto path = (dir.path / "robot.toml").string();
  std::ofstream(path) << "[robot]\nid = 3\n[safety]\nbody_radius_m = 0.15\nsafety_distance_m = 0.16\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("safety.safety_distance_m: must be at least 2 x"),
                       ConfigError);
  std::ofstream(path) << "[robot]\nid = 3\n[safety]\nbody_radius_m = 0.15\n";
  const RunConfig ok = load_run_config(path);
  CHECK(ok.app.control.robot.safety.safety_distance_m == doctest::Approx(control::default_safety_distance_m(0.15)));
}

// issue 14 item 3: two robots at one pose left the filter no safe command; the stall is detected,
// counted and recovered (tests/sim "two robots started at the same pose") and swarm-fw says so once.
TEST_CASE("an infeasible stall (another robot at the same pose) is logged once per stall, with its count") {
  std::ostringstream log;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(log);
  spdlog::default_logger()->sinks().push_back(sink);
  RobotApp app = driving_leader(0.0);
  const auto& sp = RobotAppConfig{}.control.robot.safety;
  bus::RobotState last;
  int infeasible_steps = 0;
  for (int k = 1; k <= 450; ++k) {  // 9 s at 50 Hz: the camera sees both robots at one pose throughout
    const double t = 0.02 * k;
    app.on_message(poses_at(t, {pose(1, 0, 0, 0), pose(2, 0, 0, 0)}), t);
    const auto s = app.step(t);
    infeasible_steps += s.output.safety.infeasible;
    last = s.state;
  }
  auto& sinks = spdlog::default_logger()->sinks();
  sinks.erase(std::find(sinks.begin(), sinks.end(), sink));
  const std::string text = log.str();
  int lines = 0;
  for (std::size_t at = 0; (at = text.find("safety: stall", at)) != std::string::npos; ++at) ++lines;
  MESSAGE(text);
  // Stopped stall_time_s, then recovery for recover_time_s (the camera still sees one pose, so it
  // stalls again): two stalls in 9 s with the defaults (2 s + 2 s each).
  REQUIRE(sp.stall_time_s + sp.recover_time_s < 4.5);
  CHECK(infeasible_steps > 0);
  CHECK(last.deadlock_recoveries == 2);
  CHECK(lines == 2);
  CHECK(text.find("safety: stall 1 (infeasible 1): no safe command") != std::string::npos);
  CHECK(text.find("safety: stall 2 (infeasible 2): no safe command") != std::string::npos);
}

TEST_CASE("a leader the camera sees standing while its law drives is stalled in its state, logged once, on the wire") {
  // Issue 31: a wide formation's leader froze (its turn below the drive's stop) with no flag, no log, no count.
  std::ostringstream log;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(log);
  spdlog::default_logger()->sinks().push_back(sink);
  RobotApp app = driving_leader(0.0);
  const double after = RobotAppConfig{}.control.robot.stall.after_s;
  bus::RobotState last;
  bool stalled_early = false;
  for (int k = 1; k <= 500; ++k) {  // 10 s at 50 Hz, the camera sees it where it started (blocked wheels)
    const double t = 0.02 * k;
    app.on_message(poses_at(t, {pose(1, 0, 0, 0)}), t);
    last = app.step(t).state;
    if (t < after - 0.1) stalled_early = stalled_early || last.stalled;
  }
  auto& sinks = spdlog::default_logger()->sinks();
  sinks.erase(std::find(sinks.begin(), sinks.end(), sink));
  const std::string text = log.str();
  CHECK_FALSE(stalled_early);
  CHECK(last.stalled);
  CHECK(last.leader_stalls == 1);
  CHECK(text.find("leader: stall 1 (1 since the last line)") != std::string::npos);
  CHECK(text.find("leader: stall 2") == std::string::npos);
  const auto buf = bus::encode(last);
  const auto back = bus::decode<bus::RobotState>(bus::Bytes(buf.data(), buf.size()));
  REQUIRE(back.ok());
  CHECK(back.value().stalled);
  CHECK(back.value().leader_stalls == 1);
}

namespace {

// Robot 1 leading a 10-robot wedge at 0.3 m (the outermost follower 0.75 m to the left), released, with the
// robots' poses at t = 0 and the path's reference at t = 25 s: from (0, 0) to a 90 deg left corner at (3, 0).
std::optional<control::Reference> wedge_leader_reference(std::optional<double> corner_radius_m) {
  RobotApp app(RobotAppConfig{});
  std::vector<bus::RobotPose> robots{pose(1, 0, 0, 0)};
  for (int k = 1; k < 10; ++k) {  // a 10-robot wedge at 0.3 m: the outermost follower 0.75 m to the left
    const double side = k % 2 == 1 ? 1.0 : -1.0;
    const double rank = (k + 1) / 2;
    robots.push_back(pose(k + 1, -rank * 0.3 * std::cos(kPi / 6), side * rank * 0.3 * std::sin(kPi / 6), 0));
  }
  app.on_message(poses_at(0.0, robots), 0.0);
  bus::FormationCmd wedge = column(1, 1);
  wedge.preset = "wedge";
  app.on_message(wedge, 0.0);
  REQUIRE(app.controller().is_leader());
  resume(app, 0.0);
  bus::PathCmd path;
  path.seq = 1;
  path.waypoints = {{3.0, 0.0}, {3.0, 3.0}};
  path.speed_mps = 0.1;
  path.corner_radius_m = corner_radius_m;
  app.on_message(path, 0.0);  // from where the robot is, (0, 0): a 90 deg left corner at (3, 0)
  const double t = 25.0;
  app.on_message(poses_at(t, robots), t);
  return app.step(t).output.leader.reference;
}

}  // namespace

TEST_CASE("cmd/path to a formation's leader rounds the corners to what the formation can follow") {
  // R = 0.75 + the 0.07 m body: the arc starts 0.82 m before the corner (t = 21.8 s) and lasts
  // pi R / 2 / v = 12.9 s.
  const auto reference = wedge_leader_reference(std::nullopt);
  REQUIRE(reference);
  CHECK(reference->twist.w_radps == doctest::Approx(0.1 / (0.75 + 0.07)).epsilon(0.02));
}

TEST_CASE("cmd/path with its own corner radius (3.2): that radius, and 0 keeps the sharp corner") {
  const auto wide = wedge_leader_reference(2.0);  // the arc starts 2 m before the corner: on it at t = 25 s
  REQUIRE(wide);
  CHECK(wide->twist.w_radps == doctest::Approx(0.1 / 2.0).epsilon(0.02));
  const auto sharp = wedge_leader_reference(0.0);  // still on the first leg at t = 25 s, straight
  REQUIRE(sharp);
  CHECK(sharp->twist.w_radps == 0.0);
  CHECK(sharp->pose.y_m == doctest::Approx(0.0));
}

namespace {

bus::FormationCmd group_preset(const std::string& group, int leader, std::vector<std::uint16_t> members,
                               std::uint64_t seq) {
  bus::FormationCmd f = column(leader, seq);
  f.group = group;
  f.members = std::move(members);
  return f;
}

// Robot `id` of RobotAppConfig, seeing robots 1..4 in a row, released.
RobotApp robot_seeing_four(int id, double t) {
  RobotAppConfig c;
  c.id = id;
  RobotApp app(c);
  app.on_message(poses_at(t, {pose(1, 0, 0, 0), pose(2, -0.3, 0, 0), pose(3, 0, 1, 0), pose(4, -0.3, 1, 0)}), t);
  resume(app, t);
  return app;
}

}  // namespace

TEST_CASE("groups: a robot in no group stays idle, a goal for a group moves only that group's leader") {
  RobotApp lead_a = robot_seeing_four(1, 0.0);
  RobotApp lead_b = robot_seeing_four(3, 0.0);
  CHECK_FALSE(lead_a.step(0.01).state.group.has_value());  // no formation yet: in no group
  lead_a.on_message(bus::GoalCmd{5, 1.0, 0.0, 0.1, ""}, 0.01);
  CHECK(lead_a.step(0.02).output.wheels.left_mps == 0.0);  // in no group: even the default group's goal waits
  for (RobotApp* app : {&lead_a, &lead_b}) {
    app->on_message(group_preset("a", 1, {2}, 10), 0.03);
    app->on_message(group_preset("b", 3, {4}, 11), 0.03);
    app->on_message(bus::GoalCmd{12, 1.0, 1.0, 0.1, "b"}, 0.03);
  }
  const auto a = lead_a.step(0.04);
  const auto b = lead_b.step(0.04);
  CHECK(a.state.group == std::optional<std::string>("a"));
  CHECK(b.state.group == std::optional<std::string>("b"));
  CHECK(a.state.echoed.formation == 10);
  CHECK(b.state.echoed.formation == 11);
  CHECK(b.state.echoed.goal == 12);
  CHECK(b.output.wheels.left_mps > 0.0);   // group b's leader goes
  CHECK(a.state.echoed.goal == 0);         // group a's does not take b's goal ...
  CHECK(a.output.wheels.left_mps == 0.0);  // ... and its earlier default-group goal is not its group's
}

TEST_CASE("groups: the latest formation naming a robot moves it, one redefining its group without it idles it") {
  RobotApp r2 = robot_seeing_four(2, 0.0);
  r2.on_message(group_preset("a", 1, {2}, 10), 0.01);
  CHECK(r2.step(0.02).state.group == std::optional<std::string>("a"));
  CHECK(r2.controller().is_follower());
  r2.on_message(group_preset("b", 3, {4, 2}, 11), 0.03);  // named by b: leaves a
  CHECK(r2.step(0.04).state.group == std::optional<std::string>("b"));
  CHECK(r2.controller().is_follower());
  r2.on_message(group_preset("a", 1, {}, 12), 0.05);  // a's formation again: not this robot's group now
  CHECK(r2.step(0.06).state.group == std::optional<std::string>("b"));
  r2.on_message(group_preset("b", 3, {4}, 13), 0.07);  // b without it: in no group, idle
  const auto s = r2.step(0.08);
  CHECK_FALSE(s.state.group.has_value());
  CHECK(s.state.echoed.formation == 13);  // confirmed: it left
  CHECK_FALSE(r2.controller().is_follower());
  CHECK(s.output.wheels.left_mps == 0.0);
}

TEST_CASE("groups: a leader that joins a group later takes up the group's goal sent before") {
  RobotApp app = robot_seeing_four(3, 0.0);
  app.on_message(bus::GoalCmd{20, 1.0, 1.0, 0.1, "b"}, 0.01);  // before the formation (not yet a member)
  CHECK(app.step(0.02).output.wheels.left_mps == 0.0);
  app.on_message(group_preset("b", 3, {4}, 21), 0.03);
  const auto s = app.step(0.04);
  CHECK(s.state.echoed.goal == 20);
  CHECK(s.output.wheels.left_mps > 0.0);
}

TEST_CASE("groups: a default-group preset without members (1.x) still takes every robot in poses") {
  RobotApp app = robot_seeing_four(4, 0.0);
  app.on_message(column(1, 30), 0.01);
  const auto s = app.step(0.02);
  CHECK(s.state.group == std::optional<std::string>(""));
  CHECK(app.controller().is_follower());
}

namespace {

// 100 robots in four 5 x 5 grids of 0.3 m, 6 m apart in y, all driving +x at 0.06 m/s with a wobble;
// robot 60 (group 2) crosses group 0 along -y at 0.5 m/s, so it comes near and goes far again.
bus::Poses swarm_at(double t) {
  bus::Poses p;
  p.frame_seq = static_cast<std::uint64_t>(t * 30.0);
  p.capture_time_s = t;
  for (int id = 1; id <= 100; ++id) {
    const int g = (id - 1) / 25, k = (id - 1) % 25;
    double x = 0.06 * t - 0.3 * (k / 5) + 0.004 * std::sin(3.0 * t + id);
    double y = 6.0 * g - 0.3 * (k % 5) + 0.6 + 0.004 * std::cos(2.0 * t + id);
    double th = 0.02 * std::sin(t + id);
    if (id == 60) {
      x = 0.06 * t - 0.45;
      y = 3.0 - 0.5 * t;
      th = -1.5;
    }
    auto r = pose(id, x, y, th);
    r.lost = id == 17 && t > 2.0 && t < 2.5;  // one neighbour not seen for a while
    p.robots.push_back(r);
  }
  return p;
}

bus::RobotState moving_state(int id, double t) {
  bus::RobotState s;
  s.id = static_cast<std::uint16_t>(id);
  s.stamp_s = t;
  s.v_mps = id == 60 ? 0.5 : 0.06;
  s.pose_age_s = 0.0;
  return s;
}

}  // namespace

TEST_CASE("poses read in place: a robot's control output equals the full decode's at 100 robots") {
  // For each robot under test, one app takes decode<Poses> (every entry), the other on_poses (the entries
  // it needs); both get the same states and commands, and every step's output must be the same bits.
  for (int id : {1, 7, 13, 25, 60}) {
    CAPTURE(id);
    RobotAppConfig cfg;
    cfg.id = id;
    RobotApp full(cfg);
    RobotApp part(cfg);
    const int g = (id - 1) / 25;
    bus::FormationCmd f;
    f.seq = 3;
    f.leader_id = static_cast<std::uint16_t>(25 * g + 1);
    f.preset = "grid";
    f.spacing_m = 0.3;
    f.group = "g" + std::to_string(g);
    for (int m = 25 * g + 2; m <= 25 * g + 25; ++m) f.members.push_back(static_cast<std::uint16_t>(m));
    bus::PosesView view;
    std::size_t read_max = 0;
    for (int frame = 0; frame < 240; ++frame) {  // 8 s at 30 Hz, two steps per frame
      const double t = frame / 30.0;
      const auto buf = bus::encode(swarm_at(t));
      const auto decoded = bus::decode<bus::Poses>(buf);
      REQUIRE(decoded.ok());
      REQUIRE(view.assign(buf).ok());
      full.on_message(*decoded, t + 0.001);
      REQUIRE(part.on_poses(view, t + 0.001).ok());
      read_max = std::max(read_max, part.poses_read());
      for (RobotApp* app : {&full, &part}) {
        for (int other = 1; other <= 100; ++other) app->on_message(moving_state(other, t), t + 0.002);
        if (frame == 1) {
          app->on_message(f, t);
          app->on_message(bus::GoalCmd{4, 5.0, 6.0 * g, 0.06, f.group}, t);
          resume(*app, t);
        }
      }
      for (double dt : {0.003, 0.02}) {
        const auto a = full.step(t + dt);
        const auto b = part.step(t + dt);
        REQUIRE(a.output.mode == b.output.mode);
        REQUIRE(a.output.wheels.left_mps == b.output.wheels.left_mps);
        REQUIRE(a.output.wheels.right_mps == b.output.wheels.right_mps);
        REQUIRE(a.output.safety.deadlocks == b.output.safety.deadlocks);
        REQUIRE(a.state.pose.x_m == b.state.pose.x_m);
      }
    }
    CHECK(full.known_robots() == part.known_robots());
    // It read its own group (25) and the robots near it, not all 100 (robot 60 passes through group 0). Robot 1,
    // group 0's leader, reads as far as yield_range_m (8 m): group 1 (5.4-6.6 m away) and robot 60 too, not group 2.
    CHECK(read_max <= (id == 1 ? 51U : id == 60 ? 50U : 30U));
    CHECK(read_max >= 25);
    // The states it uses (the run loop subscribes to these only): its formation's and its near robots'.
    const auto used = part.state_ids_used();
    CHECK(std::binary_search(used.begin(), used.end(), 25 * g + (id == 25 * g + 1 ? 2 : 1)));
    CHECK_FALSE(std::binary_search(used.begin(), used.end(), id));
    CHECK(used.size() <= read_max);
  }
}

TEST_CASE("poses read in place: a malformed entry the robot needs refuses the message, one it does not is not read") {
  RobotAppConfig cfg;
  cfg.id = 13;
  RobotApp app(cfg);
  bus::PosesView view;
  REQUIRE(view.assign(bus::encode(swarm_at(0.0))).ok());
  REQUIRE(app.on_poses(view, 0.001).ok());
  const auto before = app.own_capture_time_s();
  REQUIRE(before.has_value());
  for (int spoilt : {13, 12, 14}) {  // itself and a neighbour 0.3 m away
    auto p = swarm_at(0.1);
    p.robots[static_cast<std::size_t>(spoilt - 1)].quality = 1.5;
    const auto buf = bus::encode(p);
    REQUIRE(view.assign(buf).ok());
    const auto r = app.on_poses(view, 0.101);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().message() == bus::decode<bus::Poses>(buf).error().message());  // the same words as before
    CHECK(app.own_capture_time_s() == before);                                     // nothing taken in
  }
  auto p = swarm_at(0.2);
  p.robots[89].heading_rad = std::numeric_limits<double>::quiet_NaN();  // robot 90, 18 m away
  REQUIRE(view.assign(bus::encode(p)).ok());
  REQUIRE(app.on_poses(view, 0.201).ok());
  CHECK(app.own_capture_time_s() == std::optional<double>(0.2));
}

TEST_CASE("several cameras: two cameras' sightings of the robot give one blended pose, not the last camera's") {
  RobotApp app(RobotAppConfig{});
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 5.0, 0.0, 0.1}, 0.0);
  resume(app, 0.0);  // its first step predicts no motion (nothing applied yet): the estimate is the fused pose
  auto a = poses_at(1.000, {pose(1, 1.000, 0.0, 0.0)});
  auto b = poses_at(1.010, {pose(1, 1.004, 0.0, 0.0)});
  a.camera_id = 0;
  b.camera_id = 1;
  a.robots[0].quality = b.robots[0].quality = 0.5;
  app.on_message(a, 1.001);
  app.on_message(b, 1.011);
  const auto s = app.step(1.012);
  // Before: the last message's pose (1.004). Now the weighted mean of both cameras' (equal weights).
  CHECK(s.state.pose.x_m == doctest::Approx(1.002).epsilon(1e-6));
  CHECK(s.state.pose_age_s == doctest::Approx(1.012 - 1.005));  // stamped with the weighted capture time
  // Camera 1 alone now (camera 0 lost the robot): its pose.
  auto lost = poses_at(1.033, {pose(1, 1.0, 0.0, 0.0)});
  lost.robots[0].lost = true;
  app.on_message(lost, 1.034);
  auto only = poses_at(1.043, {pose(1, 1.006, 0.0, 0.0)});
  only.camera_id = 1;
  app.on_message(only, 1.044);
  CHECK(app.step(1.045).state.pose.x_m == doctest::Approx(1.006).epsilon(3e-4));  // + 2 ms of driving at most
}

TEST_CASE("several camera PCs: each camera's clock offset is estimated on its own, so both stay live") {
  RobotAppConfig cfg;
  cfg.clock = ClockSync::Mode::estimate;
  RobotApp app(cfg);
  app.on_message(column(1, 1), 0.0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, 0.0);
  resume(app, 0.0);
  // Camera 0's PC is 1234.5 s ahead, camera 1's 50 s behind; their frames interleave. One offset for both
  // (before) took every other frame as an outlier against the median of the mix.
  for (int k = 0; k < 60; ++k) {
    const double now = 0.0165 * k;
    auto p = poses_at(k % 2 ? now - 50.0 - 0.005 : now + 1234.5 - 0.005, {pose(1, 0, 0, 0)});
    p.camera_id = static_cast<std::uint16_t>(k % 2);
    app.on_message(p, now);
    const auto s = app.step(now + 0.001);
    if (k > 20) {
      CHECK(s.state.mode == bus::Mode::going_to_goal);
      CHECK(s.state.pose_age_s < 0.02);
    }
  }
}

// The e-stop matrix (tests/python/estop_matrix.py) saw it: a broker started alone serves its power-up engage,
// but a robot that reconnected took the poses it forwarded first and drove 30 ms before the replayed engage.
TEST_CASE("a bus connection made: the robot stops until the next cmd/estop word, which then decides") {
  RobotApp app = driving_leader(0.0);
  app.on_message(poses_at(0.1, {pose(1, 0.01, 0, 0)}), 0.1);
  REQUIRE(app.step(0.1).state.mode == bus::Mode::going_to_goal);
  app.on_bus_connected();                                     // a broker came back
  app.on_message(poses_at(0.2, {pose(1, 0.02, 0, 0)}), 0.2);  // its poses, before its replay
  auto s = app.step(0.2);
  CHECK(app.estop());
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.left_mps == 0.0);
  CHECK(s.output.wheels.right_mps == 0.0);
  CHECK(s.state.estop_engages.empty());  // no engage holds it: a resume is not what it waits for
  SUBCASE("its replay holds the release this robot had: it drives on") {
    app.on_message(bus::EstopCmd{2, {}, {0xB007}}, 0.22);
    CHECK(app.step(0.23).state.mode == bus::Mode::going_to_goal);
  }
  SUBCASE("its replay is a power-up engage: stopped until a resume names it") {
    app.on_message(test::engage(3, 0xF00D), 0.22);
    CHECK(app.step(0.23).state.mode == bus::Mode::estop);
    app.on_message(test::release(4, {0xF00D}), 0.3);
    CHECK(app.step(0.31).state.mode == bus::Mode::going_to_goal);
  }
}

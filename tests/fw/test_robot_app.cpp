// RobotApp: the firmware's control core between bus messages and wheels, on a simulated clock.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "jetswarm/config.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/fw/run.hpp"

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

// Robot 1 alone as leader, a goal 1 m ahead, the e-stop released: it drives.
RobotApp driving_leader(double t0) {
  RobotApp app(RobotAppConfig{});
  app.on_message(poses_at(t0, {pose(1, 0, 0, 0)}), t0);
  app.on_message(column(1, 1), t0);
  app.on_message(bus::GoalCmd{1, 1.0, 0.0, 0.1}, t0);
  app.on_message(bus::EstopCmd{1, false}, t0);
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
  app.on_message(bus::EstopCmd{1, false}, 0.02);
  CHECK(app.step(0.03).output.wheels.left_mps > 0.0);
}

TEST_CASE("the e-stop is latched: a new formation or goal does not clear it, only a resume does") {
  RobotApp app = driving_leader(0.0);
  app.on_message(bus::EstopCmd{2, true}, 0.1);
  app.on_message(poses_at(0.1, {pose(1, 0, 0, 0)}), 0.1);
  app.on_message(column(1, 2), 0.1);
  app.on_message(bus::GoalCmd{2, 2.0, 0.0, 0.1}, 0.1);
  auto s = app.step(0.12);
  CHECK(s.state.mode == bus::Mode::estop);
  CHECK(s.output.wheels.right_mps == 0.0);
  CHECK(s.state.echoed.estop == 2);
  app.on_message(bus::EstopCmd{3, false}, 0.13);
  s = app.step(0.14);
  CHECK(s.state.mode == bus::Mode::going_to_goal);
  CHECK(s.output.wheels.right_mps > 0.0);
}

TEST_CASE("the wheels stop within one control period of the pose passing its stale limit (simulated clock)") {
  RobotApp app = driving_leader(0.0);
  const double limit = RobotAppConfig{}.robot.pose_timeout_s;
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
  app.on_message(bus::EstopCmd{1, false}, 0.0);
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
  shared.on_message(bus::EstopCmd{1, false}, 0.0);
  shared.on_message(poses_at(offset, {pose(1, 0, 0, 0)}), 0.0);
  CHECK(shared.step(0.01).state.mode == bus::Mode::stale);
}

TEST_CASE("a formation change switches the role without a restart, and the state echoes its seq") {
  RobotAppConfig cfg;
  cfg.id = 2;
  RobotApp app(cfg);
  app.on_message(poses_at(0.0, {pose(1, 0, 0, 0), pose(2, -0.4, 0, 0)}), 0.0);
  app.on_message(bus::EstopCmd{1, false}, 0.0);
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

TEST_CASE("the state is published when it changes and at least at 10 Hz") {
  RobotApp app(RobotAppConfig{});  // e-stopped, no pose: nothing changes
  int published = 0;
  for (int k = 0; k < 100; ++k) published += app.step(0.02 * k).publish_state ? 1 : 0;  // 2 s
  CHECK(published >= 20);
  CHECK(published <= 21);
}

TEST_CASE("a robot config with a bad value is refused with the key named") {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-fw-cfg-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = (dir / "robot.toml").string();
  std::ofstream(path) << "[robot]\nid = 3\n[control]\nrate_hz = -50\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("control.rate_hz: must be > 0"), ConfigError);
  std::ofstream(path) << "[robot]\nid = 3\nclock = \"gps\"\n";
  CHECK_THROWS_WITH_AS(load_run_config(path), doctest::Contains("robot.clock"), ConfigError);
  std::ofstream(path) << "[robot]\nid = 3\n[board]\ntype = \"sim\"\n[bus]\nfrontend = \"tcp://127.0.0.1:7000\"\n";
  const RunConfig ok = load_run_config(path);
  CHECK(ok.app.id == 3);
  CHECK(ok.board.kind == BoardKind::sim);
  CHECK(ok.frontend == "tcp://127.0.0.1:7000");
  std::filesystem::remove_all(dir);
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

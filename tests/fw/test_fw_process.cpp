// swarm-fw as a process on loopback: a real swarm-broker, the test publishing poses and commands, and
// swarm-fw on the sim board sending its wheel speeds straight to the test (not through the broker, so
// that killing the broker does not hide what the wheels do).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>

#include "../broker/process.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/control/robot.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;

namespace {

double monotonic_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

TEST_CASE("swarm-fw on the sim board follows the control law, and stops when the broker dies") {
  test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  REQUIRE_FALSE(broker.backend.empty());

  zmq::context_t ctx(1);
  bus::Subscriber wheels(ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound());
  wheels.subscribe(bus::kWheelsPrefix);

  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-fw-proc-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string config = (dir / "robot.toml").string();
  std::ofstream(config) << "[robot]\nid = 1\n[bus]\nfrontend = \"" << broker.frontend << "\"\nbackend = \""
                        << broker.backend << "\"\nwheels_endpoint = \"" << wheels.endpoint()
                        << "\"\n[board]\ntype = \"sim\"\n[control]\nrate_hz = 50\n";
  test::Process fw({SWARM_FW_PATH, "--config", config, "--log-level", "info", "run"});

  bus::Publisher pub(ctx, broker.frontend);
  bus::FormationCmd formation;
  formation.seq = 1;
  formation.leader_id = 1;
  formation.preset = "column";
  formation.spacing_m = 0.3;
  const bus::GoalCmd goal{1, 1.0, 0.5, 0.1};  // ahead and to the left: the right wheel must be faster
  const bus::EstopCmd resume{1, false};
  auto publish_pose = [&] {
    bus::Poses p;
    p.capture_time_s = monotonic_s();  // one host: the same monotonic clock
    bus::RobotPose r;
    r.id = 1;
    r.quality = 1.0;
    p.robots = {r};
    pub.publish(p);
  };

  // Run for 3 s at 30 Hz; the commands are latched by the broker, repeated until the robot echoes them.
  std::optional<bus::Wheels> last;
  const double t_end = monotonic_s() + 3.0;
  while (monotonic_s() < t_end) {
    publish_pose();
    pub.publish(formation);
    pub.publish(goal);
    pub.publish(resume);
    const double until = monotonic_s() + 0.033;
    while (monotonic_s() < until)
      if (auto m = wheels.receive(5ms))
        if (const auto* w = std::get_if<bus::Wheels>(&m->message)) last = *w;
  }
  REQUIRE(last.has_value());

  // The control law on the same inputs: robot at the origin facing +x, goal (1, 0.5).
  control::RobotController law(1, control::RobotParams{}, control::LeaderParams{}, control::FormationGains{});
  law.set_formation(control::Formation{1, {}});
  law.set_leader_task(control::GoalTask{{1.0, 0.5}, 0.1}, 0.0);
  control::RobotInput in;
  in.time_s = 1.0;
  in.self = control::PoseStamped{{0.0, 0.0, 0.0}, 1.0};
  const auto expected = law.step(in).wheels;
  CHECK(last->right_mps > last->left_mps);
  CHECK(last->left_mps == doctest::Approx(expected.left_mps).epsilon(0.05));
  CHECK(last->right_mps == doctest::Approx(expected.right_mps).epsilon(0.05));

  // Kill the broker: no more poses. The wheels must be at zero within the stale limit (+ 200 ms).
  publish_pose();
  const double t_kill = monotonic_s();
  kill(broker.proc.pid(), SIGKILL);
  std::optional<double> t_zero;
  while (!t_zero && monotonic_s() < t_kill + 3.0) {
    if (auto m = wheels.receive(10ms))
      if (const auto* w = std::get_if<bus::Wheels>(&m->message))
        if (w->left_mps == 0.0 && w->right_mps == 0.0) t_zero = monotonic_s();
  }
  REQUIRE(t_zero.has_value());
  MESSAGE("wheels at zero " << (*t_zero - t_kill) * 1e3 << " ms after the last pose");
  CHECK(*t_zero - t_kill < control::RobotParams{}.pose_timeout_s + 0.2);

  // SIGTERM: a clean exit with the motors off.
  kill(fw.pid(), SIGTERM);
  const auto code = fw.wait_exit(5s);
  REQUIRE(code.has_value());
  CHECK(*code == 0);
  CHECK(fw.stderr_text().find("motors off") != std::string::npos);
  std::filesystem::remove_all(dir);
}

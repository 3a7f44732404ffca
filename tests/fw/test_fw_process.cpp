// swarm-fw as a process on loopback: a real swarm-broker, the test publishing poses and commands, and
// swarm-fw on the sim board sending its wheel speeds straight to the test (not through the broker, so
// that killing the broker does not hide what the wheels do).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <thread>
#include <vector>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/control/robot.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/test/temp_dir.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;

namespace {

// Robot 1 leading a 0.3 m column (formation seq 1).
bus::FormationCmd column_led_by_1() {
  bus::FormationCmd formation;
  formation.seq = 1;
  formation.leader_id = 1;
  formation.preset = "column";
  formation.spacing_m = 0.3;
  return formation;
}

// A broker, a wheels subscriber the sim board sends to, and a robot config for swarm-fw on the sim board.
struct SimRig {
  test::BrokerProcess broker{SWARM_BROKER_PATH, {"--log-level", "warn"}};
  zmq::context_t ctx{1};
  bus::Subscriber wheels{ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound()};
  std::unique_ptr<bus::Publisher> pub;
  test::EngageWatch engages{ctx, broker.backend};
  test::TempDir tmp{"jetswarm-fw-rig"};
  std::filesystem::path dir = tmp.path;
  std::string config = (dir / "robot.toml").string();
  std::uint64_t seq = 0;

  SimRig() {
    REQUIRE_FALSE(broker.frontend.empty());
    wheels.subscribe(bus::kWheelsPrefix);
    pub = std::make_unique<bus::Publisher>(ctx, broker.frontend);
    std::ofstream(config) << "[robot]\nid = 1\n[bus]\nfrontend = \"" << broker.frontend << "\"\nbackend = \""
                          << broker.backend << "\"\nwheels_endpoint = \"" << wheels.endpoint()
                          << "\"\n[board]\ntype = \"sim\"\n[control]\nrate_hz = 50\n";
  }

  double last_pose_s = 0.0;
  void publish_pose() {
    bus::Poses p;
    p.capture_time_s = last_pose_s = monotonic_s();
    bus::RobotPose r;
    r.id = 1;
    r.quality = 1.0;
    p.robots = {r};
    pub->publish(p);
  }
  // Poses, a leader's goal and a resume (a new seq each time) until the wheels turn; false after 10 s.
  bool drive_until_moving() {
    const bus::FormationCmd formation = column_led_by_1();
    int moving = 0;
    const double t_end = monotonic_s() + 10.0;
    while (moving < 10 && monotonic_s() < t_end) {
      publish_pose();
      pub->publish(formation);
      pub->publish(bus::GoalCmd{1, 1.0, 0.5, 0.1});
      pub->publish(engages.resume(1000 * ++seq));
      const double until = monotonic_s() + 0.033;
      while (monotonic_s() < until)
        if (auto m = wheels.receive(5ms))
          if (const auto* w = std::get_if<bus::Wheels>(&m->message); w && w->right_mps > 0.0) ++moving;
    }
    return moving >= 10;
  }
  // The stamp of the first zero-wheels message stamped after t0 (poses keep flowing); nullopt after 3 s.
  std::optional<double> zero_wheels_after(double t0, bool poses = true) {
    const double t_end = monotonic_s() + 3.0;
    double next_pose = 0.0;
    while (monotonic_s() < t_end) {
      if (poses && monotonic_s() >= next_pose) {
        publish_pose();
        next_pose = monotonic_s() + 0.033;
      }
      if (auto m = wheels.receive(5ms))
        if (const auto* w = std::get_if<bus::Wheels>(&m->message))
          if (w->stamp_s > t0 && w->left_mps == 0.0 && w->right_mps == 0.0) return w->stamp_s;
    }
    return std::nullopt;
  }
};

// The pid of the control loop a `run --supervise` started, from its log line.
std::optional<pid_t> loop_pid(const test::Process& p) {
  const double t_end = monotonic_s() + 5.0;
  while (monotonic_s() < t_end) {
    const std::string err = p.stderr_text();
    if (const auto at = err.find("control loop is pid "); at != std::string::npos)
      return static_cast<pid_t>(std::stol(err.substr(at + 20)));
    std::this_thread::sleep_for(10ms);
  }
  return std::nullopt;
}

// `swarm-fw run --supervise` on the rig, with its control loop's pid, driven until the wheels turn.
struct SupervisedRobot {
  test::Process fw;
  pid_t loop = -1;
  explicit SupervisedRobot(SimRig& rig)
      : fw({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run", "--supervise"}) {
    const auto child = loop_pid(fw);
    REQUIRE(child.has_value());
    loop = *child;
    REQUIRE(rig.drive_until_moving());
  }
};

// A fault's stop time as scripts/bench-faults collects it: FAULT_ROW|<fault>|<what stops the motors>|<time>.
void print_fault_row(const char* fault, const char* stopped_by, double seconds) {
  std::printf("FAULT_ROW|%s|%s|%.3f s\n", fault, stopped_by, seconds);
}

// Sends `sig` to `target` and returns the seconds from then to the first zero-wheels message's stamp.
double seconds_to_zero_wheels_after(SimRig& rig, pid_t target, int sig) {
  const double t_signal = monotonic_s();
  REQUIRE(kill(target, sig) == 0);
  const auto t_zero = rig.zero_wheels_after(t_signal);
  REQUIRE(t_zero.has_value());
  return *t_zero - t_signal;
}

}  // namespace

TEST_CASE("swarm-fw on the sim board follows the control law, and stops when the broker dies") {
  test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  REQUIRE_FALSE(broker.backend.empty());

  zmq::context_t ctx(1);
  bus::Subscriber wheels(ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound());
  wheels.subscribe(bus::kWheelsPrefix);

  const test::TempDir dir{"jetswarm-fw-proc"};
  const std::string config = (dir.path / "robot.toml").string();
  std::ofstream(config) << "[robot]\nid = 1\n[bus]\nfrontend = \"" << broker.frontend << "\"\nbackend = \""
                        << broker.backend << "\"\nwheels_endpoint = \"" << wheels.endpoint()
                        << "\"\n[board]\ntype = \"sim\"\n[control]\nrate_hz = 50\n";
  test::Process fw({SWARM_FW_PATH, "--config", config, "--log-level", "info", "run"});

  bus::Publisher pub(ctx, broker.frontend);
  test::EngageWatch engages(ctx, broker.backend);
  const bus::FormationCmd formation = column_led_by_1();
  const bus::GoalCmd goal{1, 1.0, 0.5, 0.1};  // ahead and to the left: the right wheel must be faster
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
  // A (re)started robot waits for a resume naming its start engage: each resume names every engage seen so far.
  std::optional<bus::Wheels> last;
  const double t_end = monotonic_s() + 3.0;
  for (std::uint64_t k = 1; monotonic_s() < t_end; ++k) {
    publish_pose();
    pub.publish(formation);
    pub.publish(goal);
    pub.publish(engages.resume(1000 * k));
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
}

// issue 13 item 3: a hung swarm-fw freezes its own watchdog; the supervisor (another process) stops the
// motors within 0.5 s of the loop's last tick. Times from the stamps: SIGSTOP sent (this process) to the
// supervisor's zero-wheels message (its stamp), both on this host's monotonic clock.
TEST_CASE("robot hung by SIGSTOP: the supervisor stops the wheels within 0.5 s") {
  SimRig rig;
  SupervisedRobot robot(rig);
  const double dt = seconds_to_zero_wheels_after(rig, robot.loop, SIGSTOP);
  MESSAGE("wheels at zero " << dt * 1e3 << " ms after SIGSTOP");
  // The supervisor's limit is [control] watchdog_s (0.2 s) plus its 5 ms poll: 0.5 s is the requirement.
  CHECK(dt < 0.5);
  print_fault_row(
      "robot hung (SIGSTOP)",
      "swarm-fw run --supervise: the parent sees no heartbeat for watchdog_s 0.2 s, kills the loop, writes full off",
      dt);
  CHECK(robot.fw.wait_exit(5s) == 1);  // a failure: systemd restarts it, and it comes up e-stopped
  CHECK(robot.fw.stderr_text().find("silent for") != std::string::npos);
}

// issue 30 item 4a: 10 000 far-away circles made each step cost 0.5 s (the limit cycle merged them all at every
// step): 1.8 commands a second, and under --supervise the loop was killed as hung.
TEST_CASE("10 000 far-away obstacle circles: a supervised leader keeps its command rate and is not killed") {
  SimRig rig;
  SupervisedRobot robot(rig);
  for (std::uint16_t cam = 0; cam < 40; ++cam) {  // 40 cameras' lists of 250: each within bus::kMaxObstacles
    bus::Obstacles o{monotonic_s(), {}, cam};
    for (int i = 0; i < 250; ++i) o.circles.push_back({20.0 + 0.1 * i, 10.0 + cam, 0.05});
    rig.pub->publish(o);
  }
  std::optional<double> last;
  double longest_gap = 0.0;
  int commands = 0;
  const double t0 = monotonic_s();
  double next_pose = 0.0;
  while (monotonic_s() < t0 + 3.0) {
    if (monotonic_s() >= next_pose) {
      rig.publish_pose();
      next_pose = monotonic_s() + 0.033;
    }
    if (auto m = rig.wheels.receive(5ms))
      if (const auto* w = std::get_if<bus::Wheels>(&m->message); w && w->stamp_s > t0 + 0.5) {
        if (last) longest_gap = std::max(longest_gap, w->stamp_s - *last);
        last = w->stamp_s;
        ++commands;
      }
  }
  MESSAGE(commands << " wheel commands in 2.5 s, longest gap " << longest_gap * 1e3 << " ms");
  CHECK(robot.fw.running());                                            // not killed as hung
  CHECK(robot.fw.stderr_text().find(": killed") == std::string::npos);  // "control loop silent for ...: killed"
  CHECK(commands >= 25);  // about 60 a second here; 10 a second is far above the 1.8 it was (slow builds too)
  print_fault_row("obstacle lists of 10 000 far-away circles (40 cameras x 250), supervised leader driving",
                  "nothing: culled once per list, the loop keeps its rate; longest gap between wheel commands",
                  longest_gap);
}

TEST_CASE("robot killed by SIGKILL: the supervisor stops the wheels within 0.5 s") {
  SimRig rig;
  SupervisedRobot robot(rig);
  const double dt = seconds_to_zero_wheels_after(rig, robot.loop, SIGKILL);
  MESSAGE("wheels at zero " << dt * 1e3 << " ms after kill -9");
  CHECK(dt < 0.5);  // the supervisor's waitpid poll is 5 ms
  print_fault_row("robot killed (-9)",
                  "swarm-fw run --supervise: the parent reaps the loop, writes full off (systemd: "
                  "ExecStopPost=swarm-fw motor stop)",
                  dt);
  CHECK(robot.fw.wait_exit(5s) == 128 + SIGKILL);
}

TEST_CASE("robot supervisor killed by SIGKILL: the loop gets SIGTERM and stops the wheels itself") {
  SimRig rig;
  SupervisedRobot robot(rig);
  const double dt = seconds_to_zero_wheels_after(rig, robot.fw.pid(), SIGKILL);
  MESSAGE("wheels at zero " << dt * 1e3 << " ms after kill -9 of the supervisor");
  CHECK(dt < 0.5);  // PR_SET_PDEATHSIG delivers SIGTERM at once; the loop polls its stop flag each step
  print_fault_row("robot supervisor killed (-9)",
                  "the loop itself (SIGTERM from PR_SET_PDEATHSIG; systemd: ExecStopPost=swarm-fw motor stop)", dt);
  // The loop exits by itself (no orphan left driving).
  bool gone = false;
  for (int i = 0; i < 300 && !gone; ++i) {
    gone = kill(robot.loop, 0) != 0;
    std::this_thread::sleep_for(10ms);
  }
  CHECK(gone);
}

TEST_CASE("a supervised robot stops cleanly on SIGTERM") {
  SimRig rig;
  SupervisedRobot robot(rig);
  REQUIRE(kill(robot.fw.pid(), SIGTERM) == 0);
  const auto code = robot.fw.wait_exit(5s);
  REQUIRE(code.has_value());
  CHECK(*code == 0);
  CHECK(robot.fw.stderr_text().find("motors off") != std::string::npos);
}

// The same fault under systemd (swarm-fw.service without --supervise, or a hung supervisor): this test
// plays systemd's part with the unit's numbers. It is $NOTIFY_SOCKET with WatchdogSec=300ms; when no
// WATCHDOG=1 came for 300 ms it kills the process (WatchdogSignal=SIGKILL) and runs ExecStopPost
// (swarm-fw motor stop). Measured from SIGSTOP to the ALL_LED full-off write in the stop's trace.
TEST_CASE("robot hung by SIGSTOP under systemd's watchdog: ExecStopPost stops the motors within 0.5 s") {
  SimRig rig;
  std::ofstream(rig.config) << "[robot]\nid = 1\n[bus]\nfrontend = \"" << rig.broker.frontend << "\"\nbackend = \""
                            << rig.broker.backend << "\"\n[board]\ntype = \"adafruit\"\n";
  const std::string notify_path = (rig.dir / "notify").string();
  const int sock = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  REQUIRE(sock >= 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", notify_path.c_str());
  REQUIRE(::bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0);
  const double watchdog_sec = 0.3;  // scripts/systemd/swarm-fw.service WatchdogSec=300ms
  ::setenv("NOTIFY_SOCKET", notify_path.c_str(), 1);
  ::setenv("WATCHDOG_USEC", "300000", 1);
  test::Process fw({SWARM_FW_PATH, "--config", rig.config, "--dry-run", "--log-level", "info", "run"});
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");

  // Receives one datagram, waiting at most `timeout_s`; the text, or empty.
  auto receive = [&](double timeout_s) {
    pollfd p{sock, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout_s * 1e3)) <= 0) return std::string();
    char buf[256];
    const ssize_t n = ::recv(sock, buf, sizeof buf, 0);
    return std::string(buf, n > 0 ? static_cast<std::size_t>(n) : 0);
  };
  bool ready = false;
  for (int i = 0; i < 500 && !ready; ++i) ready = receive(0.1).find("READY=1") != std::string::npos;
  REQUIRE(ready);
  int pings = 0;
  double last_ping = monotonic_s();
  const double t_ping_end = monotonic_s() + 1.0;
  double worst_gap = 0.0;
  while (monotonic_s() < t_ping_end)
    if (receive(0.1).find("WATCHDOG=1") != std::string::npos) {
      ++pings;
      worst_gap = std::max(worst_gap, monotonic_s() - last_ping);
      last_ping = monotonic_s();
    }
  MESSAGE(pings << " WATCHDOG=1 in 1 s, longest gap " << worst_gap * 1e3 << " ms");
  CHECK(worst_gap < watchdog_sec / 2);  // sd_notify at least twice per WatchdogSec

  const double t_stop = monotonic_s();
  REQUIRE(kill(fw.pid(), SIGSTOP) == 0);
  // systemd's watchdog: WatchdogSec after the last ping, with nothing heard since.
  double last = t_stop;
  while (monotonic_s() - last < watchdog_sec)
    if (receive(0.01).find("WATCHDOG=1") != std::string::npos) last = monotonic_s();
  REQUIRE(kill(fw.pid(), SIGKILL) == 0);
  REQUIRE(fw.wait_exit(2s).has_value());
  test::Process stop_post({SWARM_FW_PATH, "--config", rig.config, "--dry-run", "--i2c-trace", "motor", "stop"});
  std::optional<double> t_off;
  for (int i = 0; i < 20 && !t_off; ++i)
    if (auto line = stop_post.read_line(100ms); line && *line == "W 1 0x60 0xfd 0x10") t_off = monotonic_s();
  REQUIRE(t_off.has_value());
  const double dt = *t_off - t_stop;
  MESSAGE("ALL_LED full off written " << dt * 1e3 << " ms after SIGSTOP");
  // WatchdogSec, then 0.2 s for ExecStopPost's swarm-fw to start and write: 0.5 s. Under AddressSanitizer a
  // process starts about twice as slowly (the sanitizer stage measured 0.56 s), so its share doubles there.
#if defined(__SANITIZE_ADDRESS__)
  constexpr double kStartSlack = 2.0;
#else
  constexpr double kStartSlack = 1.0;
#endif
  CHECK(dt < watchdog_sec + 0.2 * kStartSlack);
  print_fault_row("robot hung (SIGSTOP), systemd path",
                  "WatchdogSec=300ms, WatchdogSignal=SIGKILL, ExecStopPost=swarm-fw motor stop", dt);
  CHECK(stop_post.wait_exit(2s) == 0);
  ::close(sock);
}

TEST_CASE("stale pose (the camera stops): the wheels stop within the stale limit") {
  SimRig rig;
  test::Process fw({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run"});
  REQUIRE(rig.drive_until_moving());
  const double t_last = rig.last_pose_s;  // the capture stamp of the last pose; none after it
  const auto t_zero = rig.zero_wheels_after(t_last, false);
  REQUIRE(t_zero.has_value());
  const double dt = *t_zero - t_last;
  MESSAGE("wheels at zero " << dt * 1e3 << " ms after the last pose's capture");
  CHECK(dt < control::RobotParams{}.pose_timeout_s + 0.1);  // the limit plus a few 20 ms control periods
  print_fault_row("stale pose (no pose after a capture)",
                  "the robot's stale stop: own pose older than pose_timeout_s 0.4 s", dt);
}

// issue 13 item 11: a restarted robot drove off on the broker's latched release 0.14 s after it started.
TEST_CASE("restarted robot: it comes up e-stopped despite the latched release, and drives on a resume naming it") {
  SimRig rig;
  {
    test::Process first({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run"});
    REQUIRE(rig.drive_until_moving());
    kill(first.pid(), SIGKILL);
    REQUIRE(first.wait_exit(5s).has_value());
  }
  // Only wheels stamped by the restarted process count: the first one's last commands may still be queued.
  const double t_restart = monotonic_s();
  test::Process again({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run"});
  // Poses, formation and goal as before; the broker replays the latched release; no operator resumes.
  const bus::FormationCmd formation = column_led_by_1();
  int messages = 0;
  int moving = 0;
  const double t_end = monotonic_s() + 3.0;
  while (monotonic_s() < t_end) {
    rig.publish_pose();
    rig.pub->publish(formation);
    rig.pub->publish(bus::GoalCmd{1, 1.0, 0.5, 0.1});
    const double until = monotonic_s() + 0.033;
    while (monotonic_s() < until)
      if (auto m = rig.wheels.receive(5ms))
        if (const auto* w = std::get_if<bus::Wheels>(&m->message); w != nullptr && w->stamp_s > t_restart) {
          ++messages;
          if (w->left_mps != 0.0 || w->right_mps != 0.0) ++moving;
        }
  }
  INFO("robot log:\n" << again.stderr_text());
  CHECK(messages > 50);  // it runs (50 Hz)...
  CHECK(moving == 0);    // ...with its wheels at zero
  CHECK(again.stderr_text().find("waiting for a resume that names it") != std::string::npos);
  CHECK(rig.drive_until_moving());  // an operator's resume sent now releases it
}

namespace {

// swarm-fw `id` on the sim board (its wheels go to the broker), on `broker`.
test::Process start_robot(const std::filesystem::path& dir, int id, const test::BrokerProcess& broker) {
  const auto config = (dir / ("robot" + std::to_string(id) + ".toml")).string();
  std::ofstream(config) << "[robot]\nid = " << id << "\n[bus]\nfrontend = \"" << broker.frontend << "\"\nbackend = \""
                        << broker.backend << "\"\n[board]\ntype = \"sim\"\n[control]\nrate_hz = 50\n";
  return test::Process({SWARM_FW_PATH, "--config", config, "--log-level", "info", "run"});
}

bus::FormationCmd led_alone(std::uint64_t seq, const std::string& group, std::uint16_t leader) {
  bus::FormationCmd f = column_led_by_1();
  f.seq = seq;
  f.group = group;
  f.leader_id = leader;
  return f;
}

// Poses of robots 1 and 2 (and `commands`, when given) every 33 ms until robot 1's state shows group "a"
// and robot 2's "b" (each in its group), or 10 s passed. The groups each robot's last state echoed.
std::map<int, std::optional<std::string>> pump_until_in_groups(const test::BrokerProcess& broker,
                                                               const std::vector<bus::Message>& commands) {
  zmq::context_t ctx{1};
  bus::Publisher pub(ctx, broker.frontend);
  bus::Subscriber states(ctx, broker.backend);
  states.subscribe(bus::kStatePrefix);
  std::map<int, std::optional<std::string>> groups;
  const auto in_groups = [&] {
    return groups[1] == std::optional<std::string>("a") && groups[2] == std::optional<std::string>("b");
  };
  const double t_end = monotonic_s() + 10.0;
  while (!in_groups() && monotonic_s() < t_end) {
    bus::Poses p;
    p.capture_time_s = monotonic_s();
    for (const std::uint16_t id : {std::uint16_t{1}, std::uint16_t{2}}) {
      bus::RobotPose r;
      r.id = id;
      r.x_m = id;  // 1 m apart
      r.quality = 1.0;
      p.robots.push_back(r);
    }
    pub.publish(p);
    for (const auto& m : commands) pub.publish(m);
    const double until = monotonic_s() + 0.033;
    while (monotonic_s() < until)
      if (auto m = states.receive(5ms))
        if (const auto* s = std::get_if<bus::RobotState>(&m->message)) groups[s->id] = s->group;
  }
  return groups;
}

}  // namespace

TEST_CASE(
    "two robots in two groups come back each in its own group after a broker restart (only the last group's did)") {
  test::TempDir tmp{"jetswarm-fw-groups"};
  const auto state = (tmp.path / "broker.state").string();
  {
    test::BrokerProcess broker(SWARM_BROKER_PATH, {"--state", state, "--log-level", "warn"});
    REQUIRE_FALSE(broker.frontend.empty());
    test::Process one = start_robot(tmp.path, 1, broker);
    test::Process two = start_robot(tmp.path, 2, broker);
    // The operator's formations, group a's first: each robot leads its own group.
    const auto groups = pump_until_in_groups(broker, {led_alone(1, "a", 1), led_alone(2, "b", 2)});
    INFO("robot 1:\n" << one.stderr_text() << "robot 2:\n" << two.stderr_text());
    REQUIRE(groups.at(1) == std::optional<std::string>("a"));
    REQUIRE(groups.at(2) == std::optional<std::string>("b"));
    kill(broker.proc.pid(), SIGTERM);  // systemd's restart: the latched state is written at the stop
    REQUIRE(broker.proc.wait_exit(10s) == std::optional<int>(0));
  }  // the robots are killed too: they come back with no membership of their own
  test::BrokerProcess broker(SWARM_BROKER_PATH, {"--state", state, "--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  test::Process one = start_robot(tmp.path, 1, broker);
  test::Process two = start_robot(tmp.path, 2, broker);
  // No operator now: only poses, and the broker's replay of what it latched.
  const auto groups = pump_until_in_groups(broker, {});
  INFO("robot 1:\n" << one.stderr_text() << "robot 2:\n" << two.stderr_text());
  CHECK(groups.at(1) == std::optional<std::string>("a"));
  CHECK(groups.at(2) == std::optional<std::string>("b"));
}

// The loop's own count at exit ("loop: W wake-ups for S steps") of a swarm-fw run with --duration.
struct LoopCounts {
  unsigned long wakeups = 0, steps = 0;
  std::string log;
};
LoopCounts loop_counts(test::Process& fw) {
  REQUIRE(fw.wait_exit(10s).has_value());
  LoopCounts c;
  c.log = fw.stderr_text();
  const auto at = c.log.find("loop: ");
  REQUIRE_MESSAGE(at != std::string::npos, c.log);
  REQUIRE(std::sscanf(c.log.c_str() + at, "loop: %lu wake-ups for %lu steps", &c.wakeups, &c.steps) == 2);
  return c;
}

TEST_CASE("the tick fills the gaps between poses: at a 30 Hz camera and 50 Hz, about 60 steps a second, not 80") {
  SimRig rig;
  test::Process fw({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run", "--duration", "3"});
  const auto until = std::chrono::steady_clock::now() + 3500ms;
  while (std::chrono::steady_clock::now() < until) {  // poses at 30 Hz for the whole run
    rig.publish_pose();
    std::this_thread::sleep_for(33ms);
  }
  const auto [wakeups, steps, log] = loop_counts(fw);
  INFO("wake-ups " << wakeups << ", steps " << steps << "\n" << log);
  // 3 s: 90 pose steps and a tick 20 ms after each, 180 in all (a tick on its own schedule besides the poses:
  // 240). Fewer on a starved machine, never more.
  CHECK(steps >= 60);
  CHECK(steps <= 200);
}

TEST_CASE("loop busy-waiting before each tick: at most two wake-ups per step, no zero-timeout polls") {
  // No poses: the loop steps on its 50 Hz tick only (stale). A wait rounded down to whole milliseconds
  // woke it in a loop of zero-timeout polls for the last millisecond before every tick (hundreds a tick).
  SimRig rig;
  test::Process fw({SWARM_FW_PATH, "--config", rig.config, "--log-level", "info", "run", "--duration", "1.5"});
  const auto [wakeups, steps, log] = loop_counts(fw);
  INFO("wake-ups " << wakeups << ", steps " << steps);
  CHECK(steps >= 10);  // 75 at 50 Hz; fewer only on a starved machine
  CHECK(wakeups <= 2 * steps + 5);
}

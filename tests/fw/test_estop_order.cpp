// The e-stop across a standby pair (issue 30, docs/PROTOCOL.md 4b): two real swarm-broker processes, peered both
// ways as docs/DEPLOY.md 7 deploys them, with state files; operators publishing to both; a robot's e-stop
// decision made by the firmware's own RobotApp on every cmd/estop word from both brokers' backends. Each case is
// one of the three ways robots drove off with no operator before 3.0; the check: the robot stays stopped, and
// both brokers serve the e-stop engaged.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/test/temp_dir.hpp"
#include "jetswarm/time.hpp"

using namespace jetswarm;
using namespace std::chrono_literals;

namespace {

std::vector<std::string> broker_args(const std::string& state, const std::string& peer, const std::string& window) {
  return {"--state", state, "--peer", peer, "--peer-wait", "1", "--estop-resume-window", window, "--log-level", "warn"};
}

bus::EstopCmd served(const std::string& backend) {
  const auto replay = test::replay_of(backend);
  const auto it = replay.find({std::string(bus::kEstopTopic), ""});
  REQUIRE(it != replay.end());
  return bus::decode<bus::EstopCmd>(it->second).value();
}

// A robot: RobotApp fed every e-stop word either broker sends it.
struct Robot {
  zmq::context_t ctx{1};
  std::unique_ptr<bus::Subscriber> sub;
  std::unique_ptr<fw::RobotApp> app;
  explicit Robot(const std::string& backends) { restart(backends); }
  void restart(const std::string& backends) {
    sub = std::make_unique<bus::Subscriber>(ctx, backends);
    sub->subscribe(bus::kEstopTopic);
    app = std::make_unique<fw::RobotApp>(fw::RobotAppConfig{});
  }
  double released_s = 0.0;  // how long it was released while a check watched (its wheels could have turned)
  // Takes in the words arriving over `for_s`; false if the robot was ever released meanwhile.
  bool stays_stopped(double for_s) {
    const double until = monotonic_s() + for_s;
    bool stopped = app->estop();
    double t = monotonic_s();
    while (t < until) {
      if (auto r = sub->receive(20ms)) app->on_message(r->message, monotonic_s());
      const double now = monotonic_s();
      if (!app->estop()) released_s += now - t;
      t = now;
      stopped = stopped && app->estop();
    }
    return stopped;
  }
};

// Takes in words until the robot is e-stopped (an engage on its way); false if it is not within `for_s`.
bool becomes_stopped(Robot& robot, double for_s) {
  const double until = monotonic_s() + for_s;
  while (!robot.app->estop() && monotonic_s() < until)
    if (auto r = robot.sub->receive(20ms)) robot.app->on_message(r->message, monotonic_s());
  return robot.app->estop();
}

void fault_row(const char* fault, const char* what, const Robot& robot) {
  std::printf("FAULT_ROW|%s|%s|%.3f s\n", fault, what, robot.released_s);
  std::fflush(stdout);
}

// Two brokers with fixed ports (learnt from a first start) and state files, and an operator on both frontends.
struct Pair {
  test::TempDir dir{"jetswarm-estop-order"};
  std::string state[2] = {(dir.path / "a.state").string(), (dir.path / "b.state").string()};
  std::string fe[2], be[2];
  std::optional<test::BrokerProcess> broker[2];
  zmq::context_t ctx{1};
  std::unique_ptr<bus::Publisher> op;
  std::uint64_t seq = 1000;

  Pair() {
    broker[0].emplace(SWARM_BROKER_PATH, std::vector<std::string>{"--state", state[0], "--log-level", "warn"});
    fe[0] = broker[0]->frontend;
    be[0] = broker[0]->backend;
    broker[1].emplace(SWARM_BROKER_PATH, broker_args(state[1], be[0], "30"));
    fe[1] = broker[1]->frontend;
    be[1] = broker[1]->backend;
    REQUIRE_FALSE(be[1].empty());
    kill(0);  // a restarted on its ports, following b: each the other's peer
    start(0, "30");
    op = std::make_unique<bus::Publisher>(ctx, fe[0] + "," + fe[1]);
  }
  std::string backends() const { return be[0] + "," + be[1]; }
  void kill(int b) {
    ::kill(broker[b]->proc.pid(), SIGKILL);
    REQUIRE(broker[b]->proc.wait_exit(5s));
    broker[b].reset();
  }
  void start(int b, const std::string& window) {
    broker[b].emplace(SWARM_BROKER_PATH, broker_args(state[b], be[1 - b], window), fe[b], be[b]);
    REQUIRE_FALSE(broker[b]->backend.empty());
  }
  // Publishes `word` until broker b's replay shows it merged (a new publisher's first copies may be lost).
  void send(const bus::EstopCmd& word, int b) {
    const double until = monotonic_s() + 5.0;
    for (;;) {
      op->publish(word);
      if (test::merged_into(served(be[b]), word)) return;
      REQUIRE(monotonic_s() < until);
    }
  }
  // An operator's resume: every engage in force at the brokers that are up and at the robot.
  void resume(Robot& robot) {
    std::set<bus::EngageId> ids(robot.app->estop_latch().active().begin(), robot.app->estop_latch().active().end());
    for (int b = 0; b < 2; ++b)
      if (broker[b]) {
        const auto w = served(be[b]);
        ids.insert(w.engages.begin(), w.engages.end());
      }
    const bus::EstopCmd word{++seq, {}, {ids.begin(), ids.end()}};
    for (int b = 0; b < 2; ++b)
      if (broker[b]) send(word, b);
    robot.stays_stopped(0.3);  // takes the words in
    REQUIRE_FALSE(robot.app->estop());
    robot.released_s = 0.0;  // driving, as it should: the checks after this count
  }
};

}  // namespace

TEST_CASE("staggered power-up: the broker whose file holds a newer release starts engaged behind its peer") {
  Pair p;
  Robot robot(p.backends());
  p.resume(robot);  // driving
  p.kill(0);
  // Operators stop and resume on b alone: b's file holds the newer release.
  p.send(bus::EstopCmd{++p.seq, {0xE5}, {}}, 1);
  p.send(bus::EstopCmd{++p.seq, {}, {0xE5}}, 1);
  p.kill(1);
  // The lab powers up after longer than the resume window (0 here): a first, the robot, then b.
  p.start(0, "0");
  robot.restart(p.backends());
  CHECK(robot.stays_stopped(0.5));
  p.start(1, "0");
  robot.released_s = 0.0;
  CHECK(robot.stays_stopped(2.5));  // it drove 0.36-2.27 s after b started
  CHECK(served(p.be[0]).engaged());
  CHECK(served(p.be[1]).engaged());
  fault_row("two brokers: staggered power-up, the later one's file holding a newer release",
            "nothing drives: a's power-up engage is merged by b (seqs never compared); time released in 2.5 s", robot);
}

TEST_CASE("an operator whose clock is 1 h behind: its e-stop holds against the earlier release with a larger seq") {
  Pair p;
  Robot robot(p.backends());
  p.resume(robot);
  p.kill(1);
  const auto now_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch());
  const auto behind_ms = static_cast<std::uint64_t>(now_ms.count()) - 3'600'000u;
  p.send(bus::EstopCmd{behind_ms, {0xC10C}, {}}, 0);  // through a alone; every robot confirms
  CHECK(becomes_stopped(robot, 2.0));
  robot.restart(p.backends());  // robot power-cycled: comes up e-stopped
  p.start(1, "30");             // b returns with its (larger-seq) release in its file
  robot.released_s = 0.0;
  CHECK(robot.stays_stopped(2.0));  // robot 3 drove 1.37 s after b started
  CHECK(served(p.be[0]).engaged());
  CHECK(served(p.be[1]).engaged());
  fault_row("two brokers: an operator's clock 1 h behind, a robot restarted, the other broker back",
            "nothing drives: the engage holds until a release names it; time released in 2 s", robot);
}

TEST_CASE("both brokers die in turn: the one restarted alone inside the window starts engaged, the e-stop holds") {
  Pair p;
  Robot robot(p.backends());
  p.resume(robot);
  p.kill(1);
  p.send(bus::EstopCmd{++p.seq, {0xD1E}, {}}, 0);  // swarmctl estop reaches a only
  CHECK(becomes_stopped(robot, 2.0));
  p.kill(0);
  p.start(1, "30");                 // inside the window, no peer answering
  CHECK(robot.stays_stopped(2.0));  // the robots drove 3.9 s after b started
  CHECK(served(p.be[1]).engaged());
  p.start(0, "30");                 // a returns with the engage
  CHECK(robot.stays_stopped(1.0));  // and the robots kept driving: the re-sent engage was dropped as a copy
  CHECK(served(p.be[0]).engaged());
  CHECK(served(p.be[1]).engaged());
  fault_row("two brokers down in turn, the e-stop reaching one, the other back alone inside the window",
            "nothing drives: a broker alone although it has a peer adds a power-up engage; time released in 3 s",
            robot);
}

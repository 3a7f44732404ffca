// swarm-broker over real ZeroMQ sockets on 127.0.0.1 with ephemeral ports. Most tests run the
// broker in a thread (its own context); the process tests run the swarm-broker binary.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <new>
#include <set>
#include <sstream>
#include <thread>
#include <type_traits>

#include "broker_commands.hpp"
#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/curve.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/test/temp_dir.hpp"
#include "jetswarm_generated.h"
#include "running_broker.hpp"

using namespace broker_test;  // the bus, chrono literals and the broker fixtures (broker_commands.hpp)
namespace fs = std::filesystem;

namespace {
/// A running broker whose cache holds `goal`: a watcher on cmd/goal has received it, and the broker
/// caches a command before it forwards it.
struct BrokerWithLatchedGoal {
  RunningBroker broker;
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kGoalTopic});
  explicit BrokerWithLatchedGoal(const GoalCmd& goal) { REQUIRE(publish_until_received(op, watcher, goal)); }
};

}  // namespace

TEST_CASE("the broker routes each topic to the subscribers of its prefix") {
  RunningBroker broker;
  Publisher pub = broker.publisher();
  Subscriber robot1 = broker.subscriber({state_topic(1)});
  Subscriber all_states = broker.subscriber({kStatePrefix});

  RobotState s1;
  s1.id = 1;
  RobotState s10;
  s10.id = 10;
  REQUIRE(publish_until_received(pub, robot1, s1));
  REQUIRE(publish_until_received(pub, all_states, s10));
  pub.publish(s10);
  pub.publish(s1);
  // robot1 sees only state/1/, never state/10/.
  const auto r = receive_until(
      robot1, [](const Received&) { return true; }, 2s);
  REQUIRE(r);
  CHECK(r->topic == "state/1/");
  CHECK(receive_until(
      all_states, [](const Received& m) { return m.topic == "state/1/"; }, 2s));
}

TEST_CASE("a subscriber that joins late gets the latched command before any newer one") {
  BrokerWithLatchedGoal given(GoalCmd{1, 2.4, 3.4, 0.1});
  Subscriber late = given.broker.subscriber({kCommandPrefix});
  const auto first = receive_until(late, [](const Received& r) { return r.topic == "cmd/goal"; });
  REQUIRE(first);
  CHECK(goal_seq(*first) == 1);

  given.op.publish(GoalCmd{2, 1.0, 1.0, 0.1});
  const auto second = receive_until(late, [](const Received& r) { return r.topic == "cmd/goal"; });
  REQUIRE(second);
  CHECK(goal_seq(*second) == 2);
}

TEST_CASE("a subscriber joining while commands change never gets an older one after a newer one") {
  BrokerWithLatchedGoal given(GoalCmd{1, 0, 0, 0.1});
  Subscriber late = given.broker.subscriber({kGoalTopic});
  for (std::uint64_t seq = 2; seq <= 300; ++seq) given.op.publish(GoalCmd{seq, 0, 0, 0.1});
  std::uint64_t last = 0;
  int received = 0;
  while (auto r = late.receive(500ms)) {
    if (r->topic != "cmd/goal") continue;
    CHECK(goal_seq(*r) >= last);  // equal is the replay of the value just forwarded
    last = goal_seq(*r);
    ++received;
  }
  CHECK(received > 0);
  CHECK(last == 300);
}

TEST_CASE("re-subscribing replays the latched state again (XPUB_VERBOSE)") {
  BrokerWithLatchedGoal given(GoalCmd{4, 0, 0, 0.1});
  Subscriber& robot = given.watcher;
  robot.unsubscribe(kGoalTopic);
  robot.subscribe(kGoalTopic);
  CHECK(receive_until(
      robot, [](const Received& r) { return is_goal(r, 4); }, 3s));
}

TEST_CASE("a broker that starts without state serves the e-stop engaged") {
  RunningBroker broker;
  Subscriber robot = broker.subscriber({kEstopTopic});
  const auto r = receive_until(robot, [](const Received& m) { return m.topic == "cmd/estop"; });
  REQUIRE(r);
  CHECK(std::get<EstopCmd>(r->message).engaged());
}

TEST_CASE("latched state persists across a broker restart, with the e-stop engaged again after a pause") {
  TempDir dir;
  auto config = loopback_with_state_in(dir);
  config.estop_resume_window = 0s;  // as if the restart came long after the last write (a power-up)
  std::uint64_t resumed_seq = 0;
  {
    RunningBroker broker(config);
    Publisher op = broker.publisher();
    Subscriber watcher = broker.subscriber({kCommandPrefix, kObstaclesTopic});
    REQUIRE(publish_until_received(op, watcher, GoalCmd{7, 2.0, 3.0, 0.1}));
    REQUIRE(publish_until_received(op, watcher, Obstacles{1.0, {{4.4, 7.2, 0.2}}}));
    const auto resume = publish_until_received(op, watcher, EstopCmd{11, {}, {0xE1}});
    REQUIRE(resume);
    resumed_seq = std::get<EstopCmd>(resume->message).seq;
  }  // stopping persists
  REQUIRE(fs::exists(config.state_file.value()));
  CHECK_FALSE(fs::exists(config.state_file.value() + ".tmp"));

  RunningBroker restarted(config);
  Subscriber robot = restarted.subscriber({kCommandPrefix, kObstaclesTopic});
  std::optional<GoalCmd> goal;
  std::optional<EstopCmd> estop;
  std::optional<Obstacles> obstacles;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while ((!goal || !estop || !obstacles) && std::chrono::steady_clock::now() < deadline) {
    auto r = robot.receive(50ms);
    if (!r) continue;
    if (auto* g = std::get_if<GoalCmd>(&r->message)) goal = *g;
    if (auto* e = std::get_if<EstopCmd>(&r->message)) estop = *e;
    if (auto* o = std::get_if<Obstacles>(&r->message)) obstacles = *o;
  }
  REQUIRE(goal);
  CHECK(goal->seq == 7);
  REQUIRE(obstacles);
  CHECK(obstacles->circles.at(0).x_m == 4.4);
  REQUIRE(estop);
  CHECK(estop->engaged());               // the persisted resume is not trusted across a restart
  CHECK(estop->seq == resumed_seq + 1);  // and the new seq shows robots it is a new command
}

TEST_CASE("a broker restarted quickly (a crash) serves the e-stop as it was set: released stays released") {
  TempDir dir;
  const auto config = loopback_with_state_in(dir);
  {
    RunningBroker broker(config);
    Publisher op = broker.publisher();
    Subscriber watcher = broker.subscriber({kCommandPrefix});
    // The broker's replay names its power-up engage; a resume naming it, until it comes back.
    const auto replay = receive_until(watcher, [](const Received& m) { return m.topic == "cmd/estop"; });
    REQUIRE(replay);
    const auto in_force = std::get<EstopCmd>(replay->message).engages;
    REQUIRE(in_force.size() == 1);
    bool released = false;
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while (!released && std::chrono::steady_clock::now() < deadline) {
      op.publish(EstopCmd{11, {}, in_force});
      if (auto r = watcher.receive(20ms))
        if (const auto* e = std::get_if<EstopCmd>(&r->message)) released = !e->engaged();
    }
    REQUIRE(released);
  }
  RunningBroker restarted(config);
  Subscriber robot = restarted.subscriber({kEstopTopic});
  const auto r = receive_until(robot, [](const Received& m) { return m.topic == "cmd/estop"; });
  REQUIRE(r);
  CHECK_FALSE(std::get<EstopCmd>(r->message).engaged());
  CHECK(std::get<EstopCmd>(r->message).seq == 12);
}

// The e-stop matrix (tests/python/estop_matrix.py) saw a standby broker with a corrupt file never come back: it
// refused to start, and systemd's restarts only failed again.
TEST_CASE("a malformed state file is moved aside: the broker starts without it, its e-stop engaged") {
  TempDir dir;
  const auto path = (dir.path / "broker.state").string();
  std::ofstream(path) << "this is not a flatbuffer at all";
  const auto lo = jetswarm::broker::load_latched(path);
  REQUIRE_FALSE(lo.ok());
  CHECK(lo.error().code == jetswarm::broker::kMalformedStateFile);
  CHECK(lo.error().message.find(path) != std::string::npos);

  auto config = loopback();
  config.state_file = path;
  config.estop_resume_window = std::chrono::seconds(30);  // a recent file would be trusted: this one is not
  const auto started = std::chrono::steady_clock::now();
  RunningBroker b(config);
  std::ifstream kept(jetswarm::broker::unreadable_path(path));
  std::string bytes((std::istreambuf_iterator<char>(kept)), std::istreambuf_iterator<char>());
  CHECK(bytes == "this is not a flatbuffer at all");  // nothing lost: a person can look at it
  Subscriber robot = b.subscriber({kEstopTopic});
  const auto r = receive_until(robot, [](const Received& m) { return m.topic == "cmd/estop"; });
  REQUIRE(r);
  CHECK(std::get<EstopCmd>(r->message).engaged());
  const std::chrono::duration<double> served = std::chrono::steady_clock::now() - started;
  std::printf(
      "FAULT_ROW|broker state file corrupt at start|not a stop: moved to FILE.unreadable, the broker starts "
      "without it serving the e-stop engaged; start to the engaged word at a subscriber|%.3f s\n",
      served.count());
}

TEST_CASE("save_latched writes atomically and load_latched reads back the same bytes") {
  TempDir dir;
  const auto path = (dir.path / "s").string();
  CHECK(jetswarm::broker::load_latched(path).value().empty());  // missing file: empty cache
  // Two entries of one topic (two groups' goals) stay two, in their order.
  const jetswarm::broker::LatchedEntries m{{"cmd/goal", encode(GoalCmd{1, 0, 0, 0.1, "b"})},
                                           {"cmd/x", {1, 2, 3}},
                                           {"cmd/goal", encode(GoalCmd{2, 0, 0, 0.1, "a"})}};
  REQUIRE(jetswarm::broker::save_latched(path, m).ok());
  const auto back = jetswarm::broker::load_latched(path);
  REQUIRE(back.ok());
  CHECK(back.value() == m);
}

TEST_CASE("a 1.x broker's state file still loads after the 2.0 upgrade, another major is refused") {
  TempDir dir;
  const auto write = [&](std::uint16_t major, const std::string& name) {
    flatbuffers::FlatBufferBuilder goal;
    const jetswarm::wire::ProtocolVersion v(major, 1);
    goal.Finish(jetswarm::wire::CreateGoalCmd(goal, &v, 7, 1.0, 2.0, 0.1));  // as 1.1 wrote it: no group
    flatbuffers::FlatBufferBuilder fbb;
    const auto entry = jetswarm::wire::CreateLatchedEntry(fbb, fbb.CreateString("cmd/goal"),
                                                          fbb.CreateVector(goal.GetBufferPointer(), goal.GetSize()));
    fbb.Finish(jetswarm::wire::CreateLatchedState(fbb, &v, fbb.CreateVector(&entry, 1)));
    const auto path = (dir.path / name).string();
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(fbb.GetBufferPointer()), static_cast<std::streamsize>(fbb.GetSize()));
    return path;
  };
  const auto old = jetswarm::broker::load_latched(write(1, "old.state"));
  REQUIRE_MESSAGE(old.ok(), (old.ok() ? "" : old.error().message));
  REQUIRE(find_latched(old.value(), "cmd/goal"));
  const auto goal = decode<GoalCmd>(find_latched(old.value(), "cmd/goal")->payload);
  REQUIRE(goal.ok());
  CHECK(goal->seq == 7);
  CHECK(goal->group.empty());  // the default group's
  const auto newer = jetswarm::broker::load_latched(write(4, "newer.state"));
  REQUIRE_FALSE(newer.ok());
  CHECK(newer.error().message.find("written by protocol major version 4") != std::string::npos);
}

TEST_CASE("stats/broker reports per-topic counts and the subscriber count once a second") {
  auto config = loopback();
  config.stats_period = 200ms;
  RunningBroker broker(config);
  Publisher pub = broker.publisher();
  Subscriber sub = broker.subscriber({kPosesTopic, kBrokerStatsTopic});
  REQUIRE(publish_until_received(pub, sub, Poses{1, 1.0, {}}));
  for (int i = 0; i < 9; ++i) pub.publish(Poses{2, 1.0, {}});
  const auto r = receive_until(sub, [](const Received& m) {
    const auto* s = std::get_if<BrokerStats>(&m.message);
    if (!s) return false;
    for (const auto& t : s->topics)
      if (t.topic == "poses" && t.messages >= 10) return true;
    return false;
  });
  REQUIRE(r);
  const auto& stats = std::get<BrokerStats>(r->message);
  CHECK(stats.subscribers >= 1);
  CHECK(stats.publishers >= 1);
  CHECK(stats.uptime_s > 0.0);
  // 2.2: which broker (a standby pair's two are told apart by it): the host name and the backend as bound.
  CHECK(stats.broker_id.ends_with(" " + broker.backend()));
  CHECK(stats.broker_id.size() > broker.backend().size() + 1);
}

TEST_CASE("a subscriber that stops reading does not delay the others") {
  auto config = loopback();
  config.subscriber_hwm = 1000;
  RunningBroker broker(config);
  SocketOptions small;
  small.receive_hwm = 100;
  Subscriber stalled = broker.subscriber({kStatePrefix}, small);
  SocketOptions roomy;
  roomy.receive_hwm = 10000;
  Subscriber fast = broker.subscriber({kStatePrefix}, roomy);
  SocketOptions big;
  big.send_hwm = 100000;
  Publisher pub = broker.publisher(big);
  RobotState s;
  s.id = 3;
  s.last_error = std::string(900, 'x');  // ~1 KiB messages fill the stalled path's buffers quickly
  REQUIRE(publish_until_received(pub, fast, s));
  REQUIRE(stalled.receive(2s));  // connected and subscribed; from here on it never reads

  constexpr std::uint64_t kCount = 20000;  // ~20 MB, far beyond the stalled path's HWMs and socket buffers
  std::uint64_t received = 0;
  std::uint64_t last = 0;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread sender([&] {
    for (std::uint64_t i = 1; i <= kCount; ++i) {
      s.loop_overruns = i;  // a counter the reader can check
      pub.publish(s);
      if (i % 100 == 0) std::this_thread::sleep_for(5ms);  // ~20k msg/s, ~20 MB/s: what a reader can take
    }
  });
  while (last < kCount) {
    auto r = fast.receive(3s);
    if (!r) break;
    ++received;
    last = std::get<RobotState>(r->message).loop_overruns;
  }
  sender.join();
  const auto took = std::chrono::steady_clock::now() - t0;
  CHECK(last == kCount);
  CHECK(received >= kCount * 99 / 100);  // the fast path drops (almost) nothing
  CHECK(took < 20s);
  // The stalled reader's path really did overflow: the broker dropped for it alone.
  std::uint64_t stalled_got = 0;
  while (stalled.receive_raw(200ms)) ++stalled_got;
  CHECK(stalled_got < kCount / 2);
  MESSAGE("fast subscriber: " << received << " of " << kCount << " in " << std::chrono::duration<double>(took).count()
                              << " s; stalled one kept " << stalled_got);
}

TEST_CASE("with CURVE on, a client with the wrong key gets nothing and can inject nothing") {
  const auto server = generate_keypair().value();
  const auto good = generate_keypair().value();
  const auto wrong = generate_keypair().value();
  auto config = loopback();
  config.curve = jetswarm::broker::CurveServerConfig{server.secret_z85, {good.public_z85}};
  RunningBroker broker(config);
  CHECK(broker.public_key() == server.public_z85);

  SocketOptions good_opts;
  good_opts.curve = CurveClientKeys{good.public_z85, good.secret_z85, server.public_z85};
  SocketOptions wrong_opts;
  wrong_opts.curve = CurveClientKeys{wrong.public_z85, wrong.secret_z85, server.public_z85};
  zmq::context_t ctx;
  Publisher good_pub = broker.publisher(good_opts);
  Subscriber good_sub = broker.subscriber({kCommandPrefix}, good_opts);
  Publisher wrong_pub = broker.publisher(wrong_opts);
  Subscriber wrong_sub = broker.subscriber({""}, wrong_opts);
  Subscriber plain_sub = broker.subscriber({""});

  REQUIRE(publish_until_received(good_pub, good_sub, GoalCmd{1, 0, 0, 0.1}));
  const auto until = std::chrono::steady_clock::now() + 1500ms;
  while (std::chrono::steady_clock::now() < until) {
    wrong_pub.publish(GoalCmd{666, 9, 9, 0.1});
    good_pub.publish(GoalCmd{2, 0, 0, 0.1});
    if (auto r = good_sub.receive(20ms)) CHECK_FALSE(is_goal(*r, 666));
    CHECK_FALSE(wrong_sub.receive(0ms));
    CHECK_FALSE(plain_sub.receive(0ms));
  }
  // Not even the latched replay (the e-stop, the goal) reaches an unauthenticated subscriber.
  CHECK_FALSE(wrong_sub.receive(300ms));
  CHECK_FALSE(plain_sub.receive(10ms));
}

// swarm-broker over real sockets: junk and bounded commands, groups, replays and floods (a broker in a thread).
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
// Allocations made on one thread (the broker's, while a test watches it): allocation_counter.cpp replaces
// operator new for this test binary and counts the calls made on `counted_thread`.
namespace jetswarm::test {
extern std::atomic<std::thread::id> counted_thread;
extern std::atomic<std::uint64_t> counted_allocations;
}  // namespace jetswarm::test
using jetswarm::test::counted_allocations;
using jetswarm::test::counted_thread;

namespace {

Buffer truncated(const Message& m) {
  auto b = encode(m);
  b.resize(b.size() / 2);
  return b;
}

/// The latched goals a fresh subscriber to "cmd/" receives within `window` (the replay), and the
/// number of messages on cmd/ topics outside the fixed set.
std::pair<std::vector<std::uint64_t>, int> replayed_goals(const std::string& backend,
                                                          std::chrono::milliseconds window) {
  zmq::context_t ctx;
  Subscriber late(ctx, backend);
  late.subscribe(kCommandPrefix);
  zmq::socket_t raw(ctx, zmq::socket_type::sub);
  raw.set(zmq::sockopt::subscribe, "cmd/");
  raw.connect(backend);
  std::vector<std::uint64_t> goals;
  int junk = 0;
  const auto until = std::chrono::steady_clock::now() + window;
  while (std::chrono::steady_clock::now() < until) {
    if (auto r = late.receive(10ms); r && std::holds_alternative<GoalCmd>(r->message)) goals.push_back(goal_seq(*r));
    zmq::message_t topic;
    while (raw.recv(topic, zmq::recv_flags::dontwait)) {
      if (!parse_topic(topic.to_string_view())) ++junk;
      zmq::message_t rest;
      while (topic.more() && raw.recv(rest, zmq::recv_flags::dontwait) && rest.more()) {
      }
    }
  }
  return {goals, junk};
}
}  // namespace

TEST_CASE("garbage, truncated or NaN commands never replace the last good latched one, nor persist") {
  TempDir dir;
  const auto config = loopback_with_state_in(dir);
  {
    RunningBroker broker(config);
    Publisher op = broker.publisher();
    Subscriber watcher = broker.subscriber({kGoalTopic, kObstaclesTopic});
    REQUIRE(publish_until_received(op, watcher, GoalCmd{1, 2.0, 3.0, 0.1}));
    const std::string garbage = "not a flatbuffer at all";
    const auto nan = std::numeric_limits<double>::quiet_NaN();
    for (int i = 0; i < 20; ++i) {
      op.publish_raw(kGoalTopic, as_bytes(garbage));
      op.publish_raw(kGoalTopic, truncated(GoalCmd{2, 1.0, 1.0, 0.1}));
      op.publish(GoalCmd{3, nan, 1.0, 0.1});
      op.publish(GoalCmd{4, 1e9, 1.0, 0.1});  // beyond the lab floor's bound
      op.publish_raw(kGoalTopic, {});
      op.publish_raw(kEstopTopic, as_bytes(garbage));
    }
    flush_through(op, watcher, 1.0);
    const auto [goals, junk] = replayed_goals(broker.backend(), 500ms);
    REQUIRE_FALSE(goals.empty());
    for (const auto g : goals) CHECK(g == 1);
  }
  const auto stored = jetswarm::broker::load_latched(*config.state_file);
  REQUIRE(stored.ok());
  REQUIRE(find_latched(stored.value(), "cmd/goal"));
  const auto goal = decode<GoalCmd>(find_latched(stored.value(), "cmd/goal")->payload);
  REQUIRE(goal.ok());
  CHECK(goal.value().seq == 1);
  RunningBroker restarted(config);
  const auto [goals, junk] = replayed_goals(restarted.backend(), 500ms);
  REQUIRE_FALSE(goals.empty());
  CHECK(goals.front() == 1);
}

TEST_CASE("hundreds of junk cmd topics are forwarded but never latched, and the real ones still are") {
  RunningBroker broker;
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  Subscriber junk_watcher = broker.subscriber({"cmd/junk"});
  const auto payload = encode(GoalCmd{9, 0, 0, 0.1});
  bool joined = false;  // until a junk topic comes through (the subscription has propagated)
  for (int i = 0; i < 250 && !joined; ++i) {
    op.publish_raw("cmd/junk/", payload);
    joined = junk_watcher.receive_raw(20ms).has_value();
  }
  REQUIRE(joined);
  // A join message published before the one received may still be on its way (a loaded machine: 301 of 300).
  while (junk_watcher.receive_raw(100ms)) {
  }
  for (int i = 0; i < 300; ++i) op.publish_raw("cmd/junk" + std::to_string(i) + "/", payload);
  op.publish(GoalCmd{5, 1.0, 1.0, 0.1});
  flush_through(op, watcher, 2.0);
  int forwarded = 0;
  while (auto r = junk_watcher.receive_raw(50ms))
    if (r->topic.to_string_view().starts_with("cmd/junk")) ++forwarded;
  CHECK(forwarded == 300);  // forwarded (the receivers' library rejects them), not dropped by the broker
  const auto [goals, junk] = replayed_goals(broker.backend(), 500ms);
  REQUIRE_FALSE(goals.empty());
  CHECK(goals.front() == 5);
  CHECK(junk == 0);
}

TEST_CASE("a state write that blocks does not stop forwarding (persisting is off the forwarding thread)") {
  std::signal(SIGPIPE, SIG_IGN);  // the drain below may close the FIFO under a writer
  TempDir dir;
  const auto config = loopback_with_state_in(dir);
  const std::string fifo = *config.state_file + ".tmp";
  std::atomic<bool> drain{false};
  std::thread drainer;
  {
    RunningBroker broker(config);
    // The broker writes FILE.tmp, then renames it: a FIFO there makes every write block in open()
    // until someone reads, as a hung disk would.
    REQUIRE(mkfifo(fifo.c_str(), 0600) == 0);
    Publisher op = broker.publisher();
    Subscriber robot = broker.subscriber({kPosesTopic, kGoalTopic});
    REQUIRE(publish_until_received(op, robot, GoalCmd{1, 0, 0, 0.1}));
    std::this_thread::sleep_for(2 * config.persist_min_interval);  // the writer is now blocked on the FIFO
    int poses = 0;
    for (std::uint64_t k = 0; k < 50; ++k) {
      op.publish(GoalCmd{k + 2, 0, 0, 0.1});  // more latched changes while the write hangs
      op.publish(Poses{k, 1.0, {}});
      if (receive_until(
              robot, [&](const Received& r) { return r.topic == "poses"; }, 1s))
        ++poses;
    }
    CHECK(poses == 50);
    // ... while the writer was indeed stuck: the file still holds what create() wrote, no goal.
    const auto on_disk = jetswarm::broker::load_latched(*config.state_file);
    REQUIRE(on_disk.ok());
    CHECK_FALSE(find_latched(on_disk.value(), "cmd/goal"));
    // Unblock the writer (and the final write at shutdown): read the FIFO until the broker has stopped.
    drain = true;
    drainer = std::thread([&] {
      char buf[4096];
      while (drain) {
        const int fd = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
        if (fd >= 0) {
          std::this_thread::sleep_for(5ms);
          while (::read(fd, buf, sizeof buf) > 0) {
          }
          ::close(fd);
        }
        std::this_thread::sleep_for(1ms);
      }
    });
  }
  drain = false;
  drainer.join();
}

TEST_CASE("the latched store is bounded in bytes: a larger message is forwarded, not cached") {
  auto config = loopback();
  config.max_latched_bytes = 2048;
  RunningBroker broker(config);
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  REQUIRE(publish_until_received(op, watcher, Obstacles{1.0, {{1.0, 1.0, 0.1}}}));
  Obstacles big{2.0, {}};
  for (int i = 0; i < 200; ++i) big.circles.push_back({0.01 * i, 1.0, 0.1});  // within bus::kMaxObstacles
  REQUIRE(encode(big).size() > config.max_latched_bytes);
  op.publish(big);
  const auto forwarded = receive_until(watcher, [](const Received& r) {
    const auto* o = std::get_if<Obstacles>(&r.message);
    return o && o->stamp_s == 2.0;
  });
  CHECK(forwarded);
  Subscriber late = broker.subscriber({kObstaclesTopic});
  const auto replayed = receive_until(late, [](const Received& r) { return r.topic == "obstacles"; });
  REQUIRE(replayed);
  CHECK(std::get<Obstacles>(replayed->message).stamp_s == 1.0);
}

// ---- latching per (topic, group) ---------------------------------------------------------------

namespace {

/// Log lines captured from the default logger while it lives (removed on destruction, a failed REQUIRE too).
struct LogCapture {
  std::ostringstream text;
  std::shared_ptr<spdlog::sinks::ostream_sink_mt> sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(text);
  LogCapture() { spdlog::default_logger()->sinks().push_back(sink); }
  ~LogCapture() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::find(sinks.begin(), sinks.end(), sink));
  }
  LogCapture(const LogCapture&) = delete;
  LogCapture& operator=(const LogCapture&) = delete;
};

}  // namespace

TEST_CASE(
    "two groups' formations and goals all come back to a new subscriber in arrival order (only the last group's did)") {
  RunningBroker broker;
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  // Group b first: the replay's order is the arrival order, not the topics' nor the groups' names.
  latch_in_order(op, watcher,
                 {group_formation(1, "b", 2), GoalCmd{2, 1.0, 1.0, 0.1, "b"}, group_formation(3, "a", 1),
                  GoalCmd{4, 2.0, 2.0, 0.1, "a"}});
  const std::vector<GroupCommand> expected = {
      {"cmd/formation", "b", 1}, {"cmd/goal", "b", 2}, {"cmd/formation", "a", 3}, {"cmd/goal", "a", 4}};
  CHECK(replay_of(broker.backend(), expected.size()) == expected);
  // A group's newer goal replaces its own slot only, and is now the newest.
  latch_in_order(op, watcher, {GoalCmd{5, 3.0, 3.0, 0.1, "b"}});
  const std::vector<GroupCommand> after = {
      {"cmd/formation", "b", 1}, {"cmd/formation", "a", 3}, {"cmd/goal", "a", 4}, {"cmd/goal", "b", 5}};
  CHECK(replay_of(broker.backend(), after.size()) == after);
}

TEST_CASE("a robot moved from group a to b: the replay sends b's formation last, so its newest membership wins") {
  RunningBroker broker;
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  latch_in_order(op, watcher, {group_formation(1, "a", 1, {2}), group_formation(2, "b", 3, {2})});
  const std::vector<GroupCommand> moved = {{"cmd/formation", "a", 1}, {"cmd/formation", "b", 2}};
  CHECK(replay_of(broker.backend(), moved.size()) == moved);
  // Moved back: a's new formation is the newest now, and replays last.
  latch_in_order(op, watcher, {group_formation(3, "a", 1, {2})});
  const std::vector<GroupCommand> back = {{"cmd/formation", "b", 2}, {"cmd/formation", "a", 3}};
  CHECK(replay_of(broker.backend(), back.size()) == back);
}

TEST_CASE("a subscriber joining while two groups' goals change never gets a group's older goal after a newer one") {
  RunningBroker broker;
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  latch_in_order(op, watcher, {GoalCmd{1, 0, 0, 0.1, "a"}, GoalCmd{2, 0, 0, 0.1, "b"}});
  Subscriber late = broker.subscriber({kGoalTopic});
  for (std::uint64_t seq = 3; seq <= 300; ++seq) {  // spread over about 30 ms: the subscription lands mid-stream
    op.publish(GoalCmd{seq, 0, 0, 0.1, seq % 2 ? "a" : "b"});
    if (seq % 10 == 0) std::this_thread::sleep_for(1ms);
  }
  std::map<std::string, std::uint64_t> last;
  int received = 0;
  while (auto r = late.receive(500ms)) {
    const auto* g = std::get_if<GoalCmd>(&r->message);
    if (!g) continue;
    CAPTURE(g->group);
    CHECK(g->seq >= last[g->group]);  // equal is the replay of the value just forwarded
    last[g->group] = g->seq;
    ++received;
  }
  CHECK(received > 0);
  CHECK(last["a"] == 299);
  CHECK(last["b"] == 300);
}

TEST_CASE("a latched group command of unchanged size is cached and forwarded without touching the allocator") {
  auto config = loopback();
  config.stats_period = std::chrono::hours(1);  // the stats message allocates once a period: not this path
  RunningBroker broker(config);
  Publisher op = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  latch_in_order(op, watcher, {GoalCmd{1, 1.0, 1.0, 0.1, "a"}, GoalCmd{2, 1.0, 1.0, 0.1, "b"}});  // the slots exist
  counted_allocations = 0;
  counted_thread = broker.thread_id();
  // In batches below the publisher's high-water mark (1000), so none is dropped before the broker.
  for (std::uint64_t seq = 3; seq <= 1002; ++seq) {
    op.publish(GoalCmd{seq, 1.0, 1.0, 0.1, seq % 2 ? "a" : "b"});
    if (seq % 200 == 0) latch_in_order(op, watcher, {});  // the obstacles sentinels replace their slot in place
  }
  latch_in_order(op, watcher, {});
  counted_thread = std::thread::id{};
  CHECK(counted_allocations.load() == 0);
  const std::vector<GroupCommand> expected = {{"cmd/goal", "a", 1001}, {"cmd/goal", "b", 1002}};
  CHECK(replay_of(broker.backend(), expected.size()) == expected);
}

TEST_CASE(
    "the 65th group of a topic is forwarded, not cached, and logged rate-limited (invented groups cannot grow the "
    "cache)") {
  LogCapture log;
  const auto group = [](std::size_t i) { return "g" + std::to_string(i); };
  constexpr std::size_t kRefused = 10;  // groups 65..74
  {
    RunningBroker broker;
    Publisher op = broker.publisher();
    Subscriber robot = broker.subscriber({kGoalTopic});
    Subscriber watcher = broker.subscriber({kObstaclesTopic});
    std::vector<Message> goals;
    for (std::size_t i = 0; i < kMaxGroups + kRefused; ++i) goals.push_back(GoalCmd{i + 1, 1.0, 1.0, 0.1, group(i)});
    latch_in_order(op, watcher, goals);
    std::set<std::uint64_t> forwarded;
    while (auto r = robot.receive(100ms))
      if (const auto* g = std::get_if<GoalCmd>(&r->message)) forwarded.insert(g->seq);
    CHECK(forwarded.size() == kMaxGroups + kRefused);  // every one forwarded

    auto replay = replay_of(broker.backend(), kMaxGroups);
    REQUIRE(replay.size() == kMaxGroups);
    for (std::size_t i = 0; i < kMaxGroups; ++i) CHECK(replay[i] == GroupCommand{"cmd/goal", group(i), i + 1});
    // The bound refuses new groups only: a cached group's newer goal still replaces its own.
    latch_in_order(op, watcher, {GoalCmd{500, 1.0, 1.0, 0.1, group(5)}});
    replay = replay_of(broker.backend(), kMaxGroups);
    REQUIRE(replay.size() == kMaxGroups);
    CHECK(replay.back() == GroupCommand{"cmd/goal", group(5), 500});
  }
  const std::string text = log.text.str();
  int lines = 0;
  for (std::size_t at = 0; (at = text.find("would be group 65 > 64", at)) != std::string::npos; ++at) ++lines;
  CHECK(lines >= 1);
  CHECK(lines <= 2);  // ten refusals within well under a second: one line, +1 at a second's boundary
  CHECK(text.find("in total") != std::string::npos);
}

TEST_CASE("a state file of one entry per topic (before groups were latched, 1.x payloads) loads and is served") {
  TempDir dir;
  const jetswarm::wire::ProtocolVersion v(1, 1);
  const auto payload = [](flatbuffers::FlatBufferBuilder& b) {
    return Buffer(b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize());
  };
  flatbuffers::FlatBufferBuilder formation;
  formation.Finish(jetswarm::wire::CreateFormationCmd(formation, &v, 3, 1, formation.CreateString("column"), 0.3));
  flatbuffers::FlatBufferBuilder goal;
  goal.Finish(jetswarm::wire::CreateGoalCmd(goal, &v, 7, 1.0, 2.0, 0.1));
  // As the old broker wrote it: a std::map by topic, so sorted by topic, one entry each.
  flatbuffers::FlatBufferBuilder fbb;
  std::vector<flatbuffers::Offset<jetswarm::wire::LatchedEntry>> entries;
  for (const auto& [topic, bytes] :
       {std::pair{"cmd/formation", payload(formation)}, std::pair{"cmd/goal", payload(goal)}})
    entries.push_back(jetswarm::wire::CreateLatchedEntry(fbb, fbb.CreateString(topic), fbb.CreateVector(bytes)));
  fbb.Finish(jetswarm::wire::CreateLatchedState(fbb, &v, fbb.CreateVector(entries)));
  auto config = loopback_with_state_in(dir);
  std::ofstream(*config.state_file, std::ios::binary)
      .write(reinterpret_cast<const char*>(fbb.GetBufferPointer()), static_cast<std::streamsize>(fbb.GetSize()));

  RunningBroker broker(config);
  const std::vector<GroupCommand> expected = {{"cmd/formation", "", 3}, {"cmd/goal", "", 7}};  // the default group
  CHECK(replay_of(broker.backend(), expected.size()) == expected);
}

TEST_CASE("a subscription flood costs each subscriber at most one replay per latched topic per interval") {
  RunningBroker broker;
  zmq::context_t ctx;
  Publisher op = broker.publisher();
  Subscriber observer = broker.subscriber({kGoalTopic});
  REQUIRE(publish_until_received(op, observer, GoalCmd{3, 0, 0, 0.1}));
  while (observer.receive(100ms)) {
  }
  zmq::socket_t flooder(ctx, zmq::socket_type::sub);
  flooder.set(zmq::sockopt::linger, 0);
  flooder.connect(broker.backend());
  for (int i = 0; i < 300; ++i) {
    flooder.set(zmq::sockopt::subscribe, "cmd/");
    flooder.set(zmq::sockopt::unsubscribe, "cmd/");
  }
  flooder.set(zmq::sockopt::subscribe, "cmd/");
  // An e-stop sent in the middle of the flood is forwarded at once, not queued behind the replays.
  observer.subscribe(kEstopTopic);
  std::this_thread::sleep_for(50ms);  // the observer's new subscription reaches the broker
  const auto estop_sent = std::chrono::steady_clock::now();
  op.publish(EstopCmd{1, {0xE1}, {}});
  std::optional<double> estop_s;
  std::vector<std::chrono::steady_clock::time_point> replays;
  const auto until = std::chrono::steady_clock::now() + 1500ms;
  while (std::chrono::steady_clock::now() < until) {
    auto r = observer.receive(20ms);
    if (!r) continue;
    if (is_goal(*r, 3)) replays.push_back(std::chrono::steady_clock::now());
    if (!estop_s && r->topic == "cmd/estop")
      estop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - estop_sent).count();
  }
  REQUIRE(estop_s);
  std::printf(
      "FAULT_ROW|latched-topic flood (300 subscribe/unsubscribe on cmd/)|not a stop: an e-stop sent during the "
      "flood is forwarded at once (replays coalesced to one per topic and group per 20 ms)|%.3f s\n",
      *estop_s);
  bool flooder_got_it = false;
  zmq::message_t m;
  while (flooder.recv(m, zmq::recv_flags::dontwait))
    if (m.to_string_view() == "cmd/goal") flooder_got_it = true;
  CHECK(flooder_got_it);  // the new subscription is still served
  REQUIRE_FALSE(replays.empty());
  // Spaced by the replay interval (20 ms): over the span seen, at most span / interval + 1 replays,
  // where the old broker sent one per subscribe message (about 300 within a few milliseconds).
  const double span_s = std::chrono::duration<double>(replays.back() - replays.front()).count();
  MESSAGE(replays.size() << " replays over " << span_s << " s");
  CHECK(static_cast<double>(replays.size()) <= span_s / 0.020 + 2.0);
  CHECK(replays.size() < 30);
}

TEST_CASE("CURVE refusals are logged at most once a second, with the count") {
  std::ostringstream log;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(log);
  spdlog::default_logger()->sinks().push_back(sink);
  const auto server = generate_keypair().value();
  const auto good = generate_keypair().value();
  auto config = loopback();
  config.curve = jetswarm::broker::CurveServerConfig{server.secret_z85, {good.public_z85}};
  double flood_s = 0;
  {
    RunningBroker broker(config);
    zmq::context_t ctx;
    const auto start = std::chrono::steady_clock::now();
    std::vector<std::unique_ptr<Publisher>> strangers;
    for (int i = 0; i < 40; ++i) {
      const auto wrong = generate_keypair().value();
      SocketOptions o;
      o.curve = CurveClientKeys{wrong.public_z85, wrong.secret_z85, server.public_z85};
      strangers.push_back(std::make_unique<Publisher>(ctx, broker.frontend(), o));
    }
    std::this_thread::sleep_for(1s);  // each stranger retries every reconnect interval (100 ms)
    flood_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    strangers.clear();
  }
  auto& sinks = spdlog::default_logger()->sinks();
  sinks.erase(std::find(sinks.begin(), sinks.end(), sink));
  const std::string text = log.str();
  int lines = 0;
  for (std::size_t at = 0; (at = text.find("refused client", at)) != std::string::npos; ++at) ++lines;
  CHECK(lines >= 1);
  CHECK(lines <= 2 + static_cast<int>(flood_s));  // one per second of flood, +1 first, +1 boundary
  CHECK(text.find("in total") != std::string::npos);
}

TEST_CASE("a broker secret key that is also listed as an allowed client's public key is refused") {
  const auto keys = generate_keypair().value();
  auto config = loopback();
  config.curve = jetswarm::broker::CurveServerConfig{keys.secret_z85, {keys.secret_z85}};
  const auto b = Broker::create(config);
  REQUIRE_FALSE(b.ok());
  CHECK(b.error().message.find("public key") != std::string::npos);
}

// ---- the swarm-broker binary ---------------------------------------------------------------------

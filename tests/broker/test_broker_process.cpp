// The swarm-broker binary as a process: signals, keys, configs, memory bounds, persistence, logs.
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
struct BrokerProcess : jetswarm::test::BrokerProcess {
  explicit BrokerProcess(const std::vector<std::string>& extra)
      : jetswarm::test::BrokerProcess(SWARM_BROKER_PATH, extra) {}
};
}  // namespace

TEST_CASE("swarm-broker stops cleanly on SIGTERM and SIGINT, persisting the latched state") {
  for (const int sig : {SIGTERM, SIGINT}) {
    TempDir dir;
    const auto state = (dir.path / "b.state").string();
    BrokerProcess b({"--state", state});
    REQUIRE_FALSE(b.frontend.empty());
    {
      zmq::context_t ctx;
      Publisher op(ctx, b.frontend);
      Subscriber watcher(ctx, b.backend);
      watcher.subscribe(kGoalTopic);
      REQUIRE(publish_until_received(op, watcher, GoalCmd{5, 1, 1, 0.1}));
    }
    kill(b.proc.pid(), sig);
    const auto code = b.proc.wait_exit(10s);
    REQUIRE(code);
    CHECK(*code == 0);
    const auto latched = jetswarm::broker::load_latched(state);
    REQUIRE(latched.ok());
    CHECK(find_latched(latched.value(), "cmd/goal"));
    CHECK(b.proc.stderr_text().find("stopped") != std::string::npos);
  }
}

TEST_CASE(
    "swarm-broker killed and restarted from its state file serves every group's formation and goal in arrival order") {
  TempDir dir;
  const auto state = (dir.path / "b.state").string();
  const std::vector<GroupCommand> expected = {
      {"cmd/formation", "b", 1}, {"cmd/goal", "b", 2}, {"cmd/formation", "a", 3}, {"cmd/goal", "a", 4}};
  {
    BrokerProcess b({"--state", state, "--log-level", "warn"});
    REQUIRE_FALSE(b.frontend.empty());
    zmq::context_t ctx;
    Publisher op(ctx, b.frontend);
    Subscriber watcher(ctx, b.backend);
    watcher.subscribe(kObstaclesTopic);
    latch_in_order(op, watcher,
                   {group_formation(1, "b", 2), GoalCmd{2, 1.0, 1.0, 0.1, "b"}, group_formation(3, "a", 1),
                    GoalCmd{4, 2.0, 2.0, 0.1, "a"}});
    // Persisted by the writer thread within its 200 ms interval; then a crash, not a clean stop.
    std::size_t on_disk = 0;
    const auto until = std::chrono::steady_clock::now() + 5s;
    while (on_disk < expected.size() && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(50ms);
      const auto latched = jetswarm::broker::load_latched(state);
      on_disk = 0;
      if (latched.ok())
        for (const auto& e : latched.value()) on_disk += e.topic.starts_with(kCommandPrefix) && e.topic != kEstopTopic;
    }
    REQUIRE(on_disk == expected.size());
    kill(b.proc.pid(), SIGKILL);
    REQUIRE(b.proc.wait_exit(5s));
  }
  BrokerProcess restarted({"--state", state, "--log-level", "warn"});
  REQUIRE_FALSE(restarted.backend.empty());
  CHECK(replay_of(restarted.backend, expected.size()) == expected);
}

TEST_CASE("swarm-broker refuses a missing or malformed key file with a message naming it") {
  TempDir dir;
  const auto missing = (dir.path / "nope.key").string();
  const auto clients = (dir.path / "clients.txt").string();
  std::ofstream(clients) << "# allowed\n" << generate_keypair().value().public_z85 << "\n";
  {
    BrokerProcess b({"--curve-secret", missing, "--allowed-clients", clients});
    const auto code = b.proc.wait_exit(10s);
    REQUIRE(code);
    CHECK(*code != 0);
    CHECK(b.proc.stderr_text().find(missing) != std::string::npos);
  }
  const auto bad = (dir.path / "bad.key").string();
  std::ofstream(bad) << "tooshort\n";
  {
    BrokerProcess b({"--curve-secret", bad, "--allowed-clients", clients});
    const auto code = b.proc.wait_exit(10s);
    REQUIRE(code);
    CHECK(*code != 0);
    CHECK(b.proc.stderr_text().find(bad + ":1") != std::string::npos);
  }
  const auto config = (dir.path / "broker.toml").string();
  std::ofstream(config) << "frontend = \"tcp://127.0.0.1:*\"\nbakend = \"x\"\n";
  {
    BrokerProcess b({"--config", config});
    const auto code = b.proc.wait_exit(10s);
    REQUIRE(code);
    CHECK(*code != 0);
    CHECK(b.proc.stderr_text().find("bakend") != std::string::npos);
  }
}

TEST_CASE("swarm-broker keygen writes a key pair the broker accepts") {
  TempDir dir;
  const auto prefix = (dir.path / "broker").string();
  jetswarm::test::Process keygen({SWARM_BROKER_PATH, "keygen", "--out", prefix});
  const auto code = keygen.wait_exit(10s);
  REQUIRE(code);
  CHECK(*code == 0);
  const auto secret = read_key_file(prefix + ".key");
  const auto pub = read_key_file(prefix + ".pub");
  REQUIRE(secret.ok());
  REQUIRE(pub.ok());
  CHECK(public_key_of(secret.value()).value() == pub.value());
  CHECK((fs::status(prefix + ".key").permissions() & fs::perms::others_read) == fs::perms::none);
}

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif

// Skipped under AddressSanitizer: its quarantine keeps freed memory resident, so RSS says nothing about the
// broker's queues. doctest reports it skipped; in a sanitizer build ctest lists it as not run (CMakeLists.txt).
TEST_CASE("a stalled subscriber does not grow the broker's memory beyond its high-water marks" *
          doctest::skip(kAddressSanitizer)) {
  BrokerProcess b({"--subscriber-hwm", "1000", "--log-level", "warn"});
  REQUIRE_FALSE(b.backend.empty());
  zmq::context_t ctx;
  SocketOptions small;
  small.receive_hwm = 1000;
  Subscriber stalled(ctx, b.backend, small);
  stalled.subscribe(kStatePrefix);
  SocketOptions big;
  big.send_hwm = 100000;
  Publisher pub(ctx, b.frontend, big);
  RobotState s;
  s.id = 1;
  s.last_error = std::string(1000, 'x');
  REQUIRE(publish_until_received(pub, stalled, s));
  std::this_thread::sleep_for(200ms);
  const long before_kib = b.proc.rss_kib();
  for (int i = 0; i < 100000; ++i) {  // ~110 MB through the broker towards a reader that never reads
    pub.publish(s);
    if (i % 1000 == 0) std::this_thread::sleep_for(5ms);
  }
  std::this_thread::sleep_for(1s);
  const long after_kib = b.proc.rss_kib();
  MESSAGE("broker RSS " << before_kib << " KiB -> " << after_kib << " KiB");
  // Bound: 1000 queued messages of ~1.1 KB plus socket buffers and allocator slack, far below the
  // 110 MB an unbounded queue would hold.
  CHECK(after_kib - before_kib < 40 * 1024);
}

namespace {
// The broker's stderr once it holds `text`, waiting at most 3 s for the line.
bool logged(const BrokerProcess& b, const std::string& text) {
  for (int i = 0; i < 300; ++i) {
    if (b.proc.stderr_text().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(10ms);
  }
  return false;
}
}  // namespace

// issue 30 item 4a: a valid, latched list of 10 000 far-away circles (240 KB) slowed every leader.
TEST_CASE("an obstacle list of 10 000 circles slowed a leader: swarm-broker latches none over 256, logging it") {
  BrokerProcess b({"--log-level", "warn"});
  REQUIRE_FALSE(b.frontend.empty());
  zmq::context_t ctx;
  Publisher vision(ctx, b.frontend);
  Subscriber watcher(ctx, b.backend);
  watcher.subscribe(kObstaclesTopic);
  REQUIRE(publish_until_received(vision, watcher, Obstacles{1.0, {{1.0, 1.0, 0.1}}}));
  // 10 000 circles (240 KB) exceed max_message_bytes: libzmq drops the publisher's connection on arrival.
  // 1000 (24 KB) pass the frontend: the decoder refuses them, the broker logs and forwards them, uncached.
  for (const int n : {10000, 1000}) {
    Publisher flood(ctx, b.frontend);
    Obstacles huge{2.0, {}};
    for (int i = 0; i < n; ++i) huge.circles.push_back({50.0 + 0.01 * i, 50.0, 0.1});
    for (int k = 0; k < 20; ++k) {  // the slow joiner: until the connection is up
      REQUIRE(flood.publish(huge));
      std::this_thread::sleep_for(20ms);
    }
  }
  CHECK(logged(b, "rejected 'obstacles': out_of_range: circles: 1000 elements, at most 256"));
  Subscriber late(ctx, b.backend);
  late.subscribe(kObstaclesTopic);
  const auto replayed = receive_until(late, [](const Received& r) { return r.topic == "obstacles"; });
  REQUIRE(replayed);
  CHECK(std::get<Obstacles>(replayed->message).stamp_s == 1.0);  // the last valid list stays latched
}

// issue 30 item 4c: the queue per subscriber was bounded in messages only (10 000 of up to 256 KiB): two
// subscribers that never read took the broker from 7.7 MB to 408 MB, about 2.5 GiB each at worst.
TEST_CASE("two subscribers that never read grew the broker to 408 MB: its RSS stays under the bound per subscriber" *
          doctest::skip(kAddressSanitizer)) {
  BrokerProcess b({"--log-level", "warn"});  // the defaults: 1000 messages x 64 KiB = 62.5 MiB a subscriber
  REQUIRE_FALSE(b.frontend.empty());
  zmq::context_t ctx;
  SocketOptions tiny;
  tiny.receive_hwm = 4;  // what they hold themselves stays small: the queue is the broker's
  std::vector<Subscriber> stalled;
  stalled.reserve(2);
  for (int i = 0; i < 2; ++i) stalled.emplace_back(ctx, b.backend, tiny).subscribe("");
  Subscriber reader(ctx, b.backend);
  reader.subscribe(kStatePrefix);
  SocketOptions roomy;
  roomy.send_hwm = 100000;
  Publisher pub(ctx, b.frontend, roomy);
  RobotState s;
  s.id = 1;
  for (auto& sub : stalled) REQUIRE(publish_until_received(pub, sub, s));  // connected; from here on never read
  REQUIRE(publish_until_received(pub, reader, s));
  std::this_thread::sleep_for(200ms);
  const long before_kib = b.proc.rss_kib();
  const std::string big(60 * 1024, 'x');  // 4000 x 60 KiB = 240 MB: what a 10 000-message queue would keep
  std::uint64_t got = 0;
  auto last = std::chrono::steady_clock::now();
  std::chrono::duration<double> longest_gap{0};
  std::set<std::uint64_t> states;  // their counters: each once (copies from the connection check are 0)
  const auto take = [&](std::chrono::milliseconds wait) {
    const auto r = reader.receive(wait);
    if (!r) return false;
    const auto now = std::chrono::steady_clock::now();
    longest_gap = std::max<std::chrono::duration<double>>(longest_gap, now - last);
    last = now;
    if (const auto* st = std::get_if<RobotState>(&r->message); st && st->loop_overruns > 0)
      states.insert(st->loop_overruns);
    got = states.size();
    return true;
  };
  for (std::uint32_t i = 1; i <= 4000; ++i) {
    pub.publish_raw("poses", as_bytes(big));  // forwarded as it is (the broker decodes latched topics only)
    if (i % 20 == 0) {
      s.loop_overruns = i;
      pub.publish(s);
      std::this_thread::sleep_for(2ms);
    }
    while (take(0ms)) {
    }
  }
  const auto t_end = std::chrono::steady_clock::now() + 3s;
  constexpr std::uint64_t kStates = 4000 / 20;
  while (got < kStates && std::chrono::steady_clock::now() < t_end) take(100ms);
  const long during_kib = b.proc.rss_kib();
  stalled.clear();
  // Handed back after they closed (it stayed resident): by the broker's next stats tick (1 s) after they left.
  for (int i = 0; i < 30 && b.proc.rss_kib() - before_kib > 16 * 1024; ++i) std::this_thread::sleep_for(100ms);
  const long after_kib = b.proc.rss_kib();
  MESSAGE("broker RSS " << before_kib << " KiB -> " << during_kib << " KiB with two stalled subscribers -> "
                        << after_kib << " KiB after they closed; the reader got " << got << " of " << kStates
                        << " states");
  CHECK(got == kStates);  // the other subscriber missed nothing
  // Two subscribers' bound (62.5 MiB each) and 16 MiB of allocator slack; without it, 240 MB stayed queued.
  CHECK(during_kib - before_kib < (2 * 64 + 16) * 1024);
  CHECK(after_kib - before_kib < 16 * 1024);
  std::printf(
      "FAULT_ROW|two subscribers that never read (240 MB of 60 KiB messages flooded)|not a stop: the broker queues at "
      "most 62.5 MiB for each (RSS +%ld MiB) and drops for them alone; longest gap the other subscriber saw|%.3f s\n",
      (during_kib - before_kib) / 1024, longest_gap.count());
}

TEST_CASE("swarm-broker --config with a valid file starts and stops cleanly (it aborted: logging set up twice)") {
  TempDir dir;
  const auto config = (dir.path / "broker.toml").string();
  std::ofstream(config) << "frontend = \"tcp://127.0.0.1:*\"\nbackend = \"tcp://127.0.0.1:*\"\nlog_level = \"debug\"\n"
                        << "state = \"" << (dir.path / "b.state").string() << "\"\nsubscriber_hwm = 5000\n";
  BrokerProcess b({"--config", config});
  REQUIRE_MESSAGE(!b.frontend.empty(), b.proc.stderr_text());
  CHECK(b.proc.running());
  kill(b.proc.pid(), SIGTERM);
  const auto code = b.proc.wait_exit(10s);
  REQUIRE(code);
  CHECK(*code == 0);
  CHECK(fs::exists(dir.path / "b.state"));
}

TEST_CASE("swarm-broker refuses a bad log_level in --config with exit 1 and the key named") {
  TempDir dir;
  const auto config = (dir.path / "broker.toml").string();
  std::ofstream(config) << "log_level = \"loud\"\n";
  BrokerProcess b({"--config", config});
  const auto code = b.proc.wait_exit(10s);
  REQUIRE(code);
  CHECK(*code == 1);
  CHECK(b.proc.stderr_text().find("log_level") != std::string::npos);
}

TEST_CASE("swarm-broker --state naming a directory exits 1 with a message (it aborted)") {
  TempDir dir;
  for (const auto& state : {dir.path.string(), (dir.path / "no-such-dir" / "b.state").string()}) {
    BrokerProcess b({"--state", state});
    const auto code = b.proc.wait_exit(10s);
    REQUIRE(code);
    CHECK(*code == 1);
    const auto err = b.proc.stderr_text();
    CHECK_MESSAGE(err.find(state) != std::string::npos, err);
  }
}

TEST_CASE("an engaged e-stop survives a broker killed right after forwarding it (it came back released)") {
  TempDir dir;
  const auto state = (dir.path / "b.state").string();
  constexpr int kRepeats = 5;
  int engaged_after_restart = 0;
  double worst_restart_s = 0.0;
  std::uint64_t seq = 100;
  std::optional<BrokerProcess> b;
  b.emplace(std::vector<std::string>{"--state", state, "--log-level", "warn"});
  for (int round = 0; round < kRepeats; ++round) {
    REQUIRE_FALSE(b->frontend.empty());
    zmq::context_t ctx;
    Publisher op(ctx, b->frontend);
    Subscriber watcher(ctx, b->backend);
    watcher.subscribe(kEstopTopic);
    // The release, until it comes back (the first e-stop seen may be the broker's replay).
    const auto released = [&](const Received& r) {
      const auto* e = std::get_if<EstopCmd>(&r.message);
      return e && !e->engaged() && e->seq == seq;
    };
    // A resume naming what the broker's replay holds in force (its power-up engage, or the last round's).
    const auto replay = receive_until(watcher, [](const Received& r) { return r.topic == "cmd/estop"; });
    REQUIRE(replay);
    const auto in_force = std::get<EstopCmd>(replay->message).engages;
    bool got_release = false;
    const auto until = std::chrono::steady_clock::now() + 5s;
    while (!got_release && std::chrono::steady_clock::now() < until) {
      op.publish(EstopCmd{seq, {}, in_force});
      if (auto r = watcher.receive(20ms)) got_release = released(*r);
    }
    REQUIRE(got_release);
    // A new engage at once, well within the old 200 ms persist interval; killed as soon as it is forwarded.
    ++seq;
    op.publish(EstopCmd{seq, {0x100u + static_cast<EngageId>(round)}, {}});
    const auto engaged = receive_until(watcher, [&](const Received& r) {
      const auto* e = std::get_if<EstopCmd>(&r.message);
      return e && e->engaged() && e->seq == seq;
    });
    REQUIRE(engaged);
    kill(b->proc.pid(), SIGKILL);
    REQUIRE(b->proc.wait_exit(5s));
    ++seq;

    const auto restart = std::chrono::steady_clock::now();
    b.emplace(std::vector<std::string>{"--state", state, "--log-level", "warn"});
    REQUIRE_FALSE(b->frontend.empty());
    Subscriber robot(ctx, b->backend);
    robot.subscribe(kEstopTopic);
    const auto served = receive_until(robot, [](const Received& r) { return r.topic == "cmd/estop"; });
    REQUIRE(served);
    worst_restart_s =
        std::max(worst_restart_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - restart).count());
    if (std::get<EstopCmd>(served->message).engaged()) ++engaged_after_restart;
    seq = std::get<EstopCmd>(served->message).seq + 1;
  }
  CHECK(engaged_after_restart == kRepeats);
  char row[200];
  std::snprintf(row, sizeof row,
                "FAULT_ROW|broker killed right after an e-stop|the e-stop, on disk before it is forwarded: the "
                "restarted broker serves it engaged (%d/%d)|%.2f s",
                engaged_after_restart, kRepeats, worst_restart_s);
  std::printf("%s\n", row);
}

TEST_CASE("swarm-broker logs rejected latched commands at most once a second per reason, with a count") {
  BrokerProcess b({"--log-level", "info"});
  REQUIRE_FALSE(b.frontend.empty());
  double flood_s = 0.0;
  {
    zmq::context_t ctx;
    Publisher op(ctx, b.frontend);
    Subscriber watcher(ctx, b.backend);
    watcher.subscribe(kObstaclesTopic);
    REQUIRE(publish_until_received(op, watcher, Obstacles{1.0, {}}));
    const std::string garbage = "garbage";
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < 1000; ++i) op.publish_raw(kGoalTopic, as_bytes(garbage));
    flush_through(op, watcher, 2.0);
    flood_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  kill(b.proc.pid(), SIGTERM);
  REQUIRE(b.proc.wait_exit(10s));
  const auto err = b.proc.stderr_text();
  int lines = 0;
  for (std::size_t at = 0; (at = err.find("rejected 'cmd/goal'", at)) != std::string::npos; ++at) ++lines;
  CHECK(lines >= 1);
  // One line per second of flood at most (+1 for the first, +1 for a second boundary crossed).
  CHECK(lines <= 2 + static_cast<int>(flood_s));
}

TEST_CASE("swarm-broker refuses a public key file given as --curve-secret") {
  TempDir dir;
  const auto prefix = (dir.path / "broker").string();
  REQUIRE(write_keypair(prefix, generate_keypair().value()).ok());
  const auto clients = (dir.path / "clients.txt").string();
  std::ofstream(clients) << generate_keypair().value().public_z85 << "\n";
  BrokerProcess b({"--curve-secret", prefix + ".pub", "--allowed-clients", clients});
  const auto code = b.proc.wait_exit(10s);
  REQUIRE(code);
  CHECK(*code == 1);
  const auto err = b.proc.stderr_text();
  CHECK_MESSAGE(err.find("public key") != std::string::npos, err);
}

TEST_CASE("obstacles are latched per camera: a late subscriber gets every camera's list, an empty one clears its own") {
  RunningBroker broker;
  Publisher cam0 = broker.publisher();
  Publisher cam1 = broker.publisher();
  Subscriber watcher = broker.subscriber({kObstaclesTopic});
  REQUIRE(publish_until_received(cam0, watcher, Obstacles{1.0, {{1.0, 1.0, 0.2}}, 0}));
  REQUIRE(publish_until_received(cam1, watcher, Obstacles{1.1, {{3.0, 1.0, 0.2}}, 1}));
  // Before 2.1 the second list replaced the first in the one slot: a late robot knew one camera's obstacles.
  std::map<std::uint16_t, std::size_t> seen;
  Subscriber late = broker.subscriber({kObstaclesTopic});
  for (int i = 0; i < 2; ++i) {
    const auto r = receive_until(
        late, [](const Received& m) { return m.topic == kObstaclesTopic; }, 2s);
    REQUIRE(r);
    const auto& o = std::get<Obstacles>(r->message);
    seen[o.camera_id] = o.circles.size();
  }
  CHECK(seen == std::map<std::uint16_t, std::size_t>{{0, 1}, {1, 1}});
  REQUIRE(publish_until_received(cam0, watcher, Obstacles{2.0, {}, 0}));
  Subscriber later = broker.subscriber({kObstaclesTopic});
  seen.clear();
  for (int i = 0; i < 2; ++i) {
    const auto r = receive_until(
        later, [](const Received& m) { return m.topic == kObstaclesTopic; }, 2s);
    REQUIRE(r);
    const auto& o = std::get<Obstacles>(r->message);
    seen[o.camera_id] = o.circles.size();
  }
  CHECK(seen == std::map<std::uint16_t, std::size_t>{{0, 0}, {1, 1}});
}

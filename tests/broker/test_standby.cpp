// The standby broker (issue 16 item 3): two swarm-broker processes, clients on both. A restarted broker takes
// its peer's latched state before it serves anyone; a client with two brokers gets each message once and keeps
// receiving when one is killed -9.
#include <doctest/doctest.h>

#include <atomic>
#include <csignal>
#include <fstream>
#include <map>
#include <set>
#include <thread>
#include <utility>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/curve.hpp"
#include "jetswarm/bus/duplicates.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/test/temp_dir.hpp"

using namespace jetswarm::bus;
using namespace std::chrono_literals;
using jetswarm::test::TempDir;
using Clock = std::chrono::steady_clock;

namespace jetswarm::test {
extern std::atomic<std::thread::id> counted_thread;  // allocation_counter.cpp
extern std::atomic<std::uint64_t> counted_allocations;
}  // namespace jetswarm::test

namespace {

struct Broker : jetswarm::test::BrokerProcess {
  explicit Broker(const std::vector<std::string>& extra, const std::string& fe = "tcp://127.0.0.1:*",
                  const std::string& be = "tcp://127.0.0.1:*")
      : jetswarm::test::BrokerProcess(SWARM_BROKER_PATH, extra, fe, be) {}
};

using Replay = jetswarm::test::LatchedReplay;
using jetswarm::test::group_of;
using jetswarm::test::replay_of;

EstopCmd estop_of(const Replay& replay) {
  const auto it = replay.find({std::string(kEstopTopic), ""});
  REQUIRE(it != replay.end());
  return decode<EstopCmd>(it->second).value();
}

/// Whether a broker's replay holds `c`: a command as it was sent; an e-stop word merged into the broker's own
/// (its engages in force, its releases released: docs/PROTOCOL.md 4b).
bool reflects(const Replay& replay, const Message& c) {
  const auto it = replay.find({topic_of(c), group_of(c)});
  if (it == replay.end()) return false;
  const auto* e = std::get_if<EstopCmd>(&c);
  if (!e) return it->second == encode(c);
  return jetswarm::test::merged_into(decode<EstopCmd>(it->second).value(), *e);
}

/// Publishes `commands` through one publisher connected to every frontend until each broker replays all of them
/// (a publisher's first messages may precede its connection: repeated, same seqs).
void latch_on_all(const std::string& frontends, const std::vector<std::string>& backends,
                  const std::vector<Message>& commands, const SocketOptions& options = {}) {
  zmq::context_t ctx;
  Publisher pub(ctx, frontends, options);
  const auto deadline = Clock::now() + 10s;
  for (;;) {
    for (const auto& c : commands) pub.publish(c);
    bool all = true;
    for (const auto& backend : backends) {
      const Replay r = replay_of(backend, options);
      for (const auto& c : commands) all = all && reflects(r, c);
    }
    if (all) return;
    REQUIRE(Clock::now() < deadline);
  }
}

FormationCmd formation(std::uint64_t seq, std::string group, std::uint16_t leader) {
  FormationCmd f;
  f.seq = seq;
  f.leader_id = leader;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.group = std::move(group);
  return f;
}

struct Pair {
  TempDir dir;
  std::string state_a = (dir.path / "a.state").string();
  std::string state_b = (dir.path / "b.state").string();
  std::optional<Broker> a{std::in_place, std::vector<std::string>{"--state", state_a, "--log-level", "warn"}};
  std::optional<Broker> b;
  void start_b() {
    b.emplace(std::vector<std::string>{"--state", state_b, "--peer", a->backend, "--peer-wait", "3"});
    REQUIRE_FALSE(b->backend.empty());
  }
  std::string frontends() const { return a->frontend + "," + b->frontend; }
  void kill_b() {
    kill(b->proc.pid(), SIGKILL);
    REQUIRE(b->proc.wait_exit(5s));
    b.reset();
  }
};

/// The first commands, the e-stop released: a resume naming `in_force` (the first broker's power-up engage).
std::vector<Message> first_commands(const std::vector<EngageId>& in_force) {
  return {formation(10, "", 1),
          formation(11, "blue", 4),
          GoalCmd{12, 1.0, 1.0, 0.1, ""},
          GoalCmd{13, 2.0, 1.0, 0.1, "blue"},
          PathCmd{14, {{0.5, 0.5}, {1.0, 0.5}}, 0.1, "blue"},
          ParamsCmd{15, {{"tracking.k1", 2.0}}, ""},
          Obstacles{100.0, {{1.0, 1.0, 0.1}}},
          Obstacles{101.0, {{3.0, 1.0, 0.2}}, 1},  // camera 1's list: its own slot
          EstopCmd{16, {}, in_force}};
}

}  // namespace

TEST_CASE("a broker killed -9 and restarted with --peer serves the same latched state as its peer") {
  Pair p;
  REQUIRE_FALSE(p.a->backend.empty());
  p.start_b();
  const auto first = first_commands(estop_of(replay_of(p.a->backend)).engages);
  latch_on_all(p.frontends(), {p.a->backend, p.b->backend}, first);
  p.kill_b();
  p.start_b();
  const Replay from_a = replay_of(p.a->backend);
  const Replay from_b = replay_of(p.b->backend);
  CHECK(from_a.size() == first.size());
  CHECK(from_b == from_a);  // every latched topic and group, the e-stop included (released, seq 16: not bumped)
  CHECK(estop_of(from_b).seq == 16);
  CHECK_FALSE(estop_of(from_b).engaged());
}

TEST_CASE("a restarted broker whose state file is older than its peer never serves an older command") {
  Pair p;
  REQUIRE_FALSE(p.a->backend.empty());
  p.start_b();
  latch_on_all(p.frontends(), {p.a->backend, p.b->backend}, first_commands(estop_of(replay_of(p.a->backend)).engages));
  p.kill_b();
  // While b is down: a new goal for blue, a new formation, new obstacles and the e-stop engaged reach a only.
  const std::vector<Message> later = {GoalCmd{20, 3.0, 1.5, 0.1, "blue"}, formation(21, "", 2), Obstacles{200.0, {}},
                                      EstopCmd{22, {0xE1}, {}}};
  latch_on_all(p.a->frontend, {p.a->backend}, later);
  p.start_b();
  const Replay from_a = replay_of(p.a->backend);
  const Replay from_b = replay_of(p.b->backend);
  CHECK(from_b == from_a);
  for (const auto& m : later) CHECK(reflects(from_b, m));
  CHECK(estop_of(from_b).engaged());
  CHECK(estop_of(from_b).seq == 22);
  // The state file b writes at start holds the merged state: a later restart without its peer is no older.
  const auto file = jetswarm::broker::load_latched(p.state_b);
  REQUIRE(file.ok());
  const auto* goal = jetswarm::broker::find_latched(file.value(), kEstopTopic);
  REQUIRE(goal);
  CHECK(decode<EstopCmd>(goal->payload).value().seq == 22);
}

TEST_CASE("a command that reaches only the peer while a broker runs is taken from the peer and served") {
  Pair p;
  REQUIRE_FALSE(p.a->backend.empty());
  p.start_b();
  latch_on_all(p.frontends(), {p.a->backend, p.b->backend}, {GoalCmd{30, 1.0, 1.0, 0.1, ""}});
  // Published to a alone (a client that reconnected to b late): b follows its peer's latched topics.
  latch_on_all(p.a->frontend, {p.a->backend}, {GoalCmd{31, 2.0, 2.0, 0.1, ""}});
  Replay from_b;
  const auto deadline = Clock::now() + 5s;
  do {
    from_b = replay_of(p.b->backend);
  } while (from_b[{std::string(kGoalTopic), ""}] != encode(GoalCmd{31, 2.0, 2.0, 0.1, ""}) && Clock::now() < deadline);
  CHECK(from_b[{std::string(kGoalTopic), ""}] == encode(GoalCmd{31, 2.0, 2.0, 0.1, ""}));
  // An older command from the peer never replaces a newer one: a still holds 31 after b's replay to it.
  CHECK(replay_of(p.a->backend)[{std::string(kGoalTopic), ""}] == encode(GoalCmd{31, 2.0, 2.0, 0.1, ""}));
}

TEST_CASE("a broker whose peer does not answer starts from its state file after --peer-wait") {
  TempDir dir;
  // A peer endpoint nobody binds: a port of a broker that was started and stopped.
  std::string dead;
  {
    Broker gone({"--log-level", "warn"});
    dead = gone.backend;
  }
  const auto start = Clock::now();
  Broker b({"--state", (dir.path / "b.state").string(), "--peer", dead, "--peer-wait", "0.5"});
  REQUIRE_FALSE(b.backend.empty());
  CHECK(Clock::now() - start >= 500ms);             // it waited for the peer before binding
  CHECK(estop_of(replay_of(b.backend)).engaged());  // a power-up without the peer: engaged, as without --peer
  CHECK(b.proc.stderr_text().find("did not answer") != std::string::npos);
}

TEST_CASE("a client with two brokers gets each message once and keeps receiving when one is killed -9") {
  Broker a({"--log-level", "warn"});
  Broker b({"--log-level", "warn"});
  REQUIRE_FALSE(a.backend.empty());
  REQUIRE_FALSE(b.backend.empty());
  zmq::context_t ctx;
  Publisher pub(ctx, a.frontend + "," + b.frontend);
  Subscriber sub(ctx, a.backend + "," + b.backend);
  sub.subscribe(state_topic(3));
  // Until both brokers deliver (each connection is up): a state that came twice was dropped once.
  RobotState s;
  s.id = 3;
  const auto up = Clock::now() + 10s;
  while (sub.duplicates_dropped() == 0) {
    REQUIRE(Clock::now() < up);
    s.stamp_s += 1.0;
    pub.publish(s);
    while (sub.receive(20ms)) {
    }
  }
  std::map<double, int> received;
  const auto send_and_count = [&](int n, double first) {
    for (int i = 0; i < n; ++i) {
      s.stamp_s = first + i;
      pub.publish(s);
      std::this_thread::sleep_for(2ms);  // 500 Hz, five times a robot's state rate: copies within the window
    }
    const auto deadline = Clock::now() + 5s;
    std::size_t got = 0;
    while (got < static_cast<std::size_t>(n) && Clock::now() < deadline)
      if (auto r = sub.receive(100ms)) {
        const double stamp = std::get<RobotState>(r->message).stamp_s;
        if (stamp >= first && stamp < first + n && ++received[stamp] == 1) ++got;
      }
    // Copies still in flight through the slower broker come now or never: they must be dropped too.
    while (auto r = sub.receive(200ms)) ++received[std::get<RobotState>(r->message).stamp_s];
    return got;
  };
  CHECK(send_and_count(300, 1000.0) == 300);
  const auto dropped_before = sub.duplicates_dropped();
  CHECK(dropped_before >= 250);  // most came twice (the rest: a broker's HWM); each was handed over once
  kill(a.proc.pid(), SIGKILL);
  REQUIRE(a.proc.wait_exit(5s));
  CHECK(send_and_count(300, 5000.0) == 300);  // through b alone: none lost
  for (const auto& [stamp, n] : received) CHECK_MESSAGE(n == 1, "stamp " << stamp << " handed over " << n << " times");
}

TEST_CASE("the duplicate filter allocates nothing per message") {
  DuplicateFilter filter;
  RobotState s;
  s.id = 7;
  std::vector<Buffer> payloads;
  for (std::size_t i = 0; i < 2 * DuplicateFilter::kWindow; ++i) {
    s.stamp_s = static_cast<double>(i);
    payloads.push_back(encode(s));
  }
  const std::string topic = state_topic(7);
  std::uint64_t dup = 0;
  jetswarm::test::counted_allocations = 0;
  jetswarm::test::counted_thread = std::this_thread::get_id();
  for (int round = 0; round < 2; ++round)
    for (const auto& p : payloads) {
      const auto key = message_key(topic, p);
      if (key && filter.duplicate(*key)) ++dup;
      if (key && filter.duplicate(*key)) ++dup;  // the second broker's copy
    }
  jetswarm::test::counted_thread = std::thread::id{};
  CHECK(jetswarm::test::counted_allocations.load() == 0);
  // Exactly every second copy: in round 2 each stamp left the window before it came again (a restarted
  // publisher counting from the start again is heard).
  CHECK(dup == 2 * payloads.size());
}

TEST_CASE("a broker restarted on its ports gets nothing a publisher sent while it was dead (no stale queue)") {
  Broker a({"--log-level", "warn"});
  std::optional<Broker> b{std::in_place, std::vector<std::string>{"--log-level", "warn"}};
  REQUIRE_FALSE(a.backend.empty());
  REQUIRE_FALSE(b->backend.empty());
  const std::string fe = b->frontend;
  const std::string be = b->backend;
  zmq::context_t ctx;
  Publisher pub(ctx, a.frontend + "," + fe);
  RobotState s;
  s.id = 5;
  {
    Subscriber through_b(ctx, be);
    through_b.subscribe(state_topic(5));
    const auto up = Clock::now() + 10s;
    bool heard = false;
    while (!heard) {
      REQUIRE(Clock::now() < up);
      s.stamp_s += 1.0;
      pub.publish(s);
      heard = through_b.receive(20ms).has_value();
    }
  }
  kill(b->proc.pid(), SIGKILL);
  REQUIRE(b->proc.wait_exit(5s));
  b.reset();
  // Sent while b is dead, stamped 1e6 and later: a's subscribers get them, b must never.
  for (int i = 0; i < 200; ++i) {
    s.stamp_s = 1e6 + i;
    pub.publish(s);
    std::this_thread::sleep_for(1ms);
  }
  b.emplace(std::vector<std::string>{"--log-level", "warn"}, fe, be);
  REQUIRE_FALSE(b->backend.empty());
  Subscriber through_b(ctx, be);
  through_b.subscribe(state_topic(5));
  std::size_t fresh = 0;
  const auto deadline = Clock::now() + 5s;
  while (fresh < 20 && Clock::now() < deadline) {
    s.stamp_s = 2e6 + static_cast<double>(fresh);
    pub.publish(s);
    if (auto r = through_b.receive(20ms)) {
      const double stamp = std::get<RobotState>(r->message).stamp_s;
      CHECK_MESSAGE(stamp >= 2e6, "a state sent while the broker was dead came through it: " << stamp);
      ++fresh;
    }
  }
  CHECK(fresh >= 20);
}

// docs/DEPLOY.md 7 with CURVE: both brokers hold the one key pair the clients trust and list their own public key
// (each connects to its peer as a client with that pair); --peer both ways.
TEST_CASE("two CURVE brokers peering both ways: a CURVE client through both, one killed -9 and restarted") {
  TempDir dir;
  const auto server = generate_keypair().value();
  const auto client = generate_keypair().value();
  const auto stranger = generate_keypair().value();
  const std::string prefix = (dir.path / "broker").string();
  REQUIRE(write_keypair(prefix, server));
  const std::string clients = (dir.path / "clients.txt").string();
  std::ofstream(clients) << "# the operator's client, and the brokers themselves (their peer links)\n"
                         << client.public_z85 << "\n"
                         << server.public_z85 << "\n";
  const auto args = [&](const std::string& state, std::optional<std::string> peer) {
    std::vector<std::string> a = {"--curve-secret", prefix + ".key", "--allowed-clients", clients,
                                  "--state",        state,           "--log-level",       "warn"};
    if (peer) a.insert(a.end(), {"--peer", *peer, "--peer-wait", "3"});
    return a;
  };
  const std::string state_a = (dir.path / "a.state").string();
  const std::string state_b = (dir.path / "b.state").string();
  // a first, b following a; then a restarted on its ports following b: each --peer the other, as deployed.
  std::optional<Broker> a{std::in_place, args(state_a, std::nullopt)};
  REQUIRE_FALSE(a->backend.empty());
  std::optional<Broker> b{std::in_place, args(state_b, a->backend)};
  REQUIRE_FALSE(b->backend.empty());
  const std::string fe_a = a->frontend, be_a = a->backend, fe_b = b->frontend, be_b = b->backend;
  kill(a->proc.pid(), SIGKILL);
  REQUIRE(a->proc.wait_exit(5s));
  a.emplace(args(state_a, be_b), fe_a, be_a);
  REQUIRE_FALSE(a->backend.empty());

  SocketOptions keys;
  keys.curve = CurveClientKeys{client.public_z85, client.secret_z85, server.public_z85};
  SocketOptions wrong;
  wrong.curve = CurveClientKeys{stranger.public_z85, stranger.secret_z85, server.public_z85};
  const std::vector<Message> first = {formation(40, "", 1), GoalCmd{41, 1.0, 1.0, 0.1, ""},
                                      EstopCmd{42, {}, estop_of(replay_of(be_a, keys)).engages}};
  latch_on_all(fe_a + "," + fe_b, {be_a, be_b}, first, keys);
  CHECK(replay_of(be_a, wrong).empty());  // CURVE is on: a key not listed gets nothing, not even the e-stop

  // A command that reaches b only is followed by a over CURVE (a's --peer), and the other way round.
  latch_on_all(fe_b, {be_b}, {GoalCmd{43, 2.0, 1.0, 0.1, "blue"}}, keys);
  latch_on_all(fe_a, {be_a}, {GoalCmd{44, 2.0, 2.0, 0.1, "red"}}, keys);
  const auto follows = [&](const std::string& backend, const GoalCmd& g) {
    const auto deadline = Clock::now() + 5s;
    do {
      if (replay_of(backend, keys)[{std::string(kGoalTopic), g.group}] == encode(g)) return true;
    } while (Clock::now() < deadline);
    return false;
  };
  CHECK(follows(be_a, GoalCmd{43, 2.0, 1.0, 0.1, "blue"}));
  CHECK(follows(be_b, GoalCmd{44, 2.0, 2.0, 0.1, "red"}));

  // The client: publishing to both, subscribing to both; each state handed over once.
  zmq::context_t ctx;
  Publisher pub(ctx, fe_a + "," + fe_b, keys);
  Subscriber sub(ctx, be_a + "," + be_b, keys);
  sub.subscribe(state_topic(7));
  RobotState s;
  s.id = 7;
  const auto up = Clock::now() + 10s;
  while (sub.duplicates_dropped() == 0) {  // both brokers deliver
    REQUIRE(Clock::now() < up);
    s.stamp_s += 1.0;
    pub.publish(s);
    while (sub.receive(20ms)) {
    }
  }
  const auto deliver = [&](int n, double first_stamp) {
    // What came before first: a backlog of one broker's pipe longer than the other's would put the two copies of
    // each new message more than the filter's window (64 of a source) apart.
    while (sub.receive(100ms)) {
    }
    std::map<double, int> got;
    for (int i = 0; i < n; ++i) {
      s.stamp_s = first_stamp + i;
      pub.publish(s);
      std::this_thread::sleep_for(5ms);
    }
    const auto deadline = Clock::now() + 5s;
    while (got.size() < static_cast<std::size_t>(n) && Clock::now() < deadline)
      if (auto r = sub.receive(100ms)) ++got[std::get<RobotState>(r->message).stamp_s];
    while (auto r = sub.receive(200ms)) ++got[std::get<RobotState>(r->message).stamp_s];  // late copies: dropped
    int once = 0;
    for (const auto& [stamp, copies] : got) {
      CHECK_MESSAGE(copies == 1, "stamp " << stamp << " handed over " << copies << " times");
      once += stamp >= first_stamp && stamp < first_stamp + n && copies == 1;
    }
    return once;
  };
  CHECK(deliver(100, 1000.0) == 100);

  // b killed -9: the client keeps receiving through a, and its new commands (the e-stop engaged) latch on a.
  kill(b->proc.pid(), SIGKILL);
  REQUIRE(b->proc.wait_exit(5s));
  b.reset();
  CHECK(deliver(100, 2000.0) == 100);
  const std::vector<Message> while_down = {GoalCmd{45, 3.0, 1.5, 0.1, ""}, EstopCmd{46, {0xE1}, {}}};
  latch_on_all(fe_a, {be_a}, while_down, keys);

  // b restarted on its ports: it takes a's latched state over CURVE before it serves, and delivers again.
  b.emplace(args(state_b, be_a), fe_b, be_b);
  REQUIRE_FALSE(b->backend.empty());
  const Replay from_a = replay_of(be_a, keys);
  const Replay from_b = replay_of(be_b, keys);
  CHECK(from_a.size() == 5);  // formation, the default group's, blue's and red's goals, the e-stop
  CHECK(from_b == from_a);
  for (const auto& m : while_down) CHECK(reflects(from_b, m));
  CHECK(estop_of(from_b).engaged());
  CHECK(estop_of(from_b).seq == 46);
  Subscriber through_b(ctx, be_b, keys);
  through_b.subscribe(state_topic(7));
  const auto again = Clock::now() + 10s;
  bool heard = false;
  while (!heard && Clock::now() < again) {  // the client's publisher reconnects to the restarted b
    s.stamp_s += 1.0;
    pub.publish(s);
    heard = through_b.receive(20ms).has_value();
  }
  CHECK(heard);
  const auto dropped_before = sub.duplicates_dropped();
  CHECK(deliver(100, 3000.0) == 100);
  CHECK(sub.duplicates_dropped() > dropped_before);  // both brokers deliver again: copies came, and were dropped
}

// swarm-record as a process: a real swarm-broker on loopback, publishers from the bus library, a
// SIGTERM stop, then the file read back by our reader and by @mcap/core under Node.js.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/topics.hpp"
#include "jetswarm/mcap/reader.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/test/temp_dir.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using jetswarm::test::Process;
using jetswarm::test::TempDir;
namespace bus = jetswarm::bus;

namespace {

struct BrokerProcess : jetswarm::test::BrokerProcess {
  BrokerProcess() : jetswarm::test::BrokerProcess(SWARM_BROKER_PATH) { REQUIRE_FALSE(backend.empty()); }
};

// Reads the recorder's stdout until a line contains `what` (the lines seen go to `seen_lines`).
bool wait_for_line(Process& p, const std::string& what, std::string& seen_lines, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    const auto line =
        p.read_line(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
    if (!line) return false;
    seen_lines += *line + "\n";
    if (line->find(what) != std::string::npos) return true;
  }
  return false;
}

// Publishes on `topic` until `sub` sees it: the publisher's connection and the broker's
// subscriptions are then established (ZeroMQ's slow joiner).
void warm_up(bus::Publisher& pub, bus::Subscriber& sub, std::string_view topic) {
  const std::uint8_t p[] = {0};
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline) {
    pub.publish_raw(topic, p);
    while (auto raw = sub.receive_raw(20ms))
      if (raw->topic.to_string_view() == topic) return;
  }
  FAIL("no warm-up message came back through the broker in 10 s");
}

// swarm-record on a fresh broker's backend writing `name` in a temp dir (with `args`), up once the broker's
// latched cmd/estop reached it; and the test's publisher and subscriber (to `sub_topic`) through the broker,
// warmed up on `warm_topic`.
struct Recording {
  TempDir dir;
  std::string file;
  BrokerProcess broker;
  Process rec;
  std::string seen_lines;
  zmq::context_t ctx;
  bus::Publisher pub{ctx, broker.frontend};
  bus::Subscriber sub{ctx, broker.backend};
  Recording(const std::string& name, const std::vector<std::string>& args, std::string_view sub_topic,
            std::string_view warm_topic)
      : file((dir.path / name).string()), rec([&] {
          std::vector<std::string> argv = {SWARM_RECORD_PATH, "--backend", broker.backend, "--out", file};
          argv.insert(argv.end(), args.begin(), args.end());
          return argv;
        }()) {
    // The broker replays the latched cmd/estop as soon as the recorder's subscription reaches it.
    REQUIRE_MESSAGE(wait_for_line(rec, "new channel cmd/estop", seen_lines, 15s), seen_lines, rec.stderr_text());
    sub.subscribe(sub_topic);
    warm_up(pub, sub, warm_topic);
  }
};

std::map<std::string, int> count_topics(const std::string& path, bool& complete) {
  auto r = jetswarm::mcap::Reader::open(path);
  REQUIRE_MESSAGE(r, (r ? std::string() : r.error().message));  // evaluated on success too (doctest -s)
  std::map<std::string, int> n;
  while (auto m = r.value().next()) ++n[std::string(m->topic)];
  complete = r.value().complete();
  return n;
}

}  // namespace

TEST_CASE("swarm-record: --help explains it, a bad endpoint or an unwritable file fail clearly") {
  {
    Process p({SWARM_RECORD_PATH, "--help"});
    std::string out;
    while (auto line = p.read_line(5s)) out += *line + "\n";
    CHECK(p.wait_exit(5s) == 0);
    CHECK(out.find("MCAP") != std::string::npos);
    CHECK(out.find("--backend") != std::string::npos);
    CHECK(out.find("--out") != std::string::npos);
  }
  TempDir dir;
  const auto out = (dir.path / "x.mcap").string();
  {
    Process p({SWARM_RECORD_PATH, "--backend", "not-an-endpoint", "--out", out});
    CHECK(p.wait_exit(10s) == 1);
    CHECK(p.stderr_text().find("cannot connect to backend 'not-an-endpoint'") != std::string::npos);
    CHECK_FALSE(fs::exists(out));  // nothing created for a recording that never started
  }
  {
    Process p({SWARM_RECORD_PATH, "--backend", "tcp://127.0.0.1:1", "--out", "/nonexistent-dir/x.mcap"});
    CHECK(p.wait_exit(10s) == 1);
    CHECK(p.stderr_text().find("cannot create /nonexistent-dir/x.mcap") != std::string::npos);
  }
}

TEST_CASE("swarm-record: records every topic through a broker, stops on SIGTERM, @mcap/core reads it back") {
  // Small chunks (2 KiB) so that this short recording has many, for the truncation check. The warm-up topic
  // is not a protocol topic: recorded without a schema.
  Recording r("run.mcap", {"--progress", "1", "--chunk-kib", "2"}, "", "test/warmup");
  auto& [dir, file, broker, rec, seen_lines, ctx, pub, sub] = r;

  const std::map<std::string, int> want = {{"poses", 200}, {"state/1/", 100}, {"cmd/goal", 5}, {"wheels/2/", 100}};
  // What the Foxglove channels draw besides the robots: an obstacle and a formation of 1, 2, 3.
  REQUIRE(pub.publish(bus::Obstacles{0.0, {{1.5, 0.5, 0.2}}}));
  bus::FormationCmd column;
  column.seq = 1;
  column.leader_id = 3;
  column.preset = "column";
  column.spacing_m = 0.1;
  column.members = {2, 1};
  REQUIRE(pub.publish(column));
  for (int i = 0; i < 200; ++i) {
    bus::Poses poses;
    poses.frame_seq = static_cast<std::uint64_t>(i);
    poses.capture_time_s = 0.01 * i;
    for (std::uint16_t id = 1; id <= 3; ++id) poses.robots.push_back({id, 0.1 * id, 0.2, 0.3, 0.9, false});
    REQUIRE(pub.publish(poses));
    if (i % 2 == 0) {
      bus::RobotState s;
      s.id = 1;
      s.stamp_s = 0.01 * i;
      s.pose_age_s = 0.02;
      REQUIRE(pub.publish(s));
      REQUIRE(pub.publish(bus::Wheels{2, 0.01 * i, 0.1, 0.12}));
    }
    if (i % 40 == 0) REQUIRE(pub.publish(bus::GoalCmd{static_cast<std::uint64_t>(i), 1.0, 2.0, 0.15}));
    if (i % 10 == 0) std::this_thread::sleep_for(2ms);  // well below every high-water mark
  }
  // Our own subscriber sees them all: the broker forwarded every one (the recorder's HWM is larger).
  std::map<std::string, int> seen;
  const auto deadline = std::chrono::steady_clock::now() + 15s;
  while (seen != want && std::chrono::steady_clock::now() < deadline)
    if (auto raw = sub.receive_raw(100ms)) {
      const std::string topic(raw->topic.to_string_view());
      if (want.count(topic)) ++seen[topic];
    }
  REQUIRE(seen == want);
  std::this_thread::sleep_for(300ms);

  REQUIRE(kill(rec.pid(), SIGTERM) == 0);
  const auto code = rec.wait_exit(15s);
  while (auto line = rec.read_line(100ms)) seen_lines += *line + "\n";
  INFO(seen_lines, rec.stderr_text());
  REQUIRE(code == 0);
  CHECK(seen_lines.find("closed " + file) != std::string::npos);

  // Our reader: a complete file with exactly what was published.
  bool complete = false;
  const auto counts = count_topics(file, complete);
  CHECK(complete);
  for (const auto& [topic, n] : want) CHECK_MESSAGE(counts.at(topic) == n, topic);
  CHECK(counts.at("test/warmup") >= 1);

  // @mcap/core: channels, schemas, counts, and a copy cut inside its last chunk.
  const auto node_dir = std::string(JETSWARM_BINARY_DIR) + "/node";
  {
    Process npm({"/bin/bash", std::string(JETSWARM_SOURCE_DIR) + "/tests/record/npm_install.sh", node_dir});
    std::string out;
    while (auto line = npm.read_line(250s)) out += *line + "\n";
    const auto npm_code = npm.wait_exit(10s);
    REQUIRE_MESSAGE(npm_code == 0, "could not install @mcap/core with npm; the test needs it:\n", out,
                    npm.stderr_text());
  }
  const auto expect = (dir.path / "expect.json").string();
  std::ofstream(expect) << R"({"exact": {"poses": 200, "state/1/": 100, "cmd/goal": 5, "wheels/2/": 100},
    "at_least": {"test/warmup": 1, "cmd/estop": 1},
    "schemas": {"poses": "jetswarm.wire.Poses", "state/1/": "jetswarm.wire.State",
                "cmd/goal": "jetswarm.wire.GoalCmd", "wheels/2/": "jetswarm.wire.Wheels",
                "cmd/estop": "jetswarm.wire.EstopCmd"},
    "no_schema": ["test/warmup"]})";
  Process node({"/usr/bin/env", "node", std::string(JETSWARM_SOURCE_DIR) + "/tests/record/check_mcap.mjs", node_dir,
                file, expect});
  std::string out;
  while (auto line = node.read_line(60s)) out += *line + "\n";
  const auto node_code = node.wait_exit(10s);
  MESSAGE("@mcap/core: ", out);
  REQUIRE_MESSAGE(node_code != 127, "node not found on PATH (scripts/setup installs nodejs)");
  CHECK_MESSAGE(node_code == 0, out, node.stderr_text());

  // The Foxglove channels recorded beside them: every message valid against @foxglove/schemas, a scene
  // and a /tf per poses frame drawn, with the 3 robots, the obstacle, the goal and the formation's set points.
  const auto fox_expect = (dir.path / "foxglove.json").string();
  std::ofstream(fox_expect) << R"({"robots": 3, "obstacles": 1, "goal": true, "setpoints": true, "plots": true})";
  Process fox({"/usr/bin/env", "node", std::string(JETSWARM_SOURCE_DIR) + "/tests/record/check_foxglove.mjs", node_dir,
               file, fox_expect});
  std::string fox_out;
  while (auto line = fox.read_line(60s)) fox_out += *line + "\n";
  const auto fox_code = fox.wait_exit(10s);
  MESSAGE("Foxglove channels: ", fox_out);
  CHECK_MESSAGE(fox_code == 0, fox_out, fox.stderr_text());
  // At most foxglove::kMcapFrameRateHz of log time: the 200 frames came in a burst of a few tens of ms.
  CHECK(counts.at("/jetswarm/scene") >= 1);
  CHECK(counts.at("/jetswarm/scene") < 200);
  CHECK(counts.at("/tf") == counts.at("/jetswarm/scene"));
}

TEST_CASE("swarm-record --no-foxglove: the raw topics only") {
  Recording r("raw.mcap", {"--no-foxglove"}, "poses", "poses");
  auto& [dir, file, broker, rec, seen_lines, ctx, pub, sub] = r;
  REQUIRE(pub.publish(bus::Poses{1, 0.0, {{1, 0.1, 0.2, 0.3, 0.9, false}}}));
  std::this_thread::sleep_for(300ms);
  REQUIRE(kill(rec.pid(), SIGTERM) == 0);
  REQUIRE(rec.wait_exit(15s) == 0);
  bool complete = false;
  const auto counts = count_topics(file, complete);
  CHECK(complete);
  CHECK(counts.at("poses") >= 1);
  CHECK(counts.count("/jetswarm/scene") == 0);
  CHECK(counts.count("/tf") == 0);
}

TEST_CASE("swarm-record: a recorder killed with SIGKILL leaves a file readable up to its last chunk") {
  // Warmed up on poses itself, so count what the test subscriber saw instead of a fixed number.
  Recording r("killed.mcap", {"--topics", "poses", "cmd/"}, "poses", "poses");
  auto& [dir, file, broker, rec, seen_lines, ctx, pub, sub] = r;
  for (int i = 0; i < 50; ++i) REQUIRE(pub.publish(bus::Poses{static_cast<std::uint64_t>(i), 0.0, {}}));
  // A chunk is written once it is 1 s old; wait for that, then kill without any chance to close.
  std::this_thread::sleep_for(2500ms);
  REQUIRE(kill(rec.pid(), SIGKILL) == 0);
  REQUIRE(rec.wait_exit(10s) == 128 + SIGKILL);

  bool complete = true;
  const auto counts = count_topics(file, complete);
  CHECK_FALSE(complete);
  CHECK(counts.at("poses") >= 51);  // the warm-up message(s) and all 50
  CHECK(counts.at("cmd/estop") >= 1);
  CHECK(counts.count("stats/broker") == 0);  // not subscribed
}

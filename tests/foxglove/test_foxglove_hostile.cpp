// swarm-foxglove against hostile clients on loopback (hostile_test.mjs): a 20 MB message, a deeply nested
// one, a flood of ops whose status replies are never read, a flood of pings whose pongs are never read.
// Before its limits one 20 MB message took the server from 9 MB to 1.49 GB and its live view from 30 Hz to
// under 6 Hz, 7 s late. The bus here is this test's own publisher standing in for the broker's backend:
// three robots' poses at 50 Hz, so the server's rate limit (30 Hz) is what a viewer sees.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;

namespace {

// A field of /proc/PID/status in KiB ("VmRSS", "VmHWM"), or -1.
long proc_status_kib(pid_t pid, const std::string& field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.starts_with(field + ":")) return std::stol(line.substr(field.size() + 1));
  return -1;
}

// KiB as MB, for the log.
double mb(long kib) { return static_cast<double>(kib) / 1024.0; }

// Three robots driving round a circle, one poses frame every 20 ms, until `stop`.
void publish_poses(bus::Publisher& pub, const std::atomic<bool>& stop) {
  for (std::uint64_t seq = 1; !stop.load(); ++seq) {
    bus::Poses p;
    p.frame_seq = seq;
    p.capture_time_s = monotonic_s();
    for (std::uint16_t id = 1; id <= 3; ++id) {
      const double a = 0.02 * static_cast<double>(seq) + id;
      // The heading in (-pi, pi], as the schema has it (the server drops a frame with one outside).
      p.robots.push_back({id, std::cos(a), std::sin(a), std::remainder(a, 2.0 * M_PI), 1.0, false});
    }
    pub.publish(p);
    std::this_thread::sleep_for(20ms);
  }
}

}  // namespace

TEST_CASE(
    "a 20 MB message, a deep-nesting message, a status flood and a ping flood each get their client closed, "
    "swarm-foxglove's peak memory stays under 32 MB and another viewer keeps half its rate") {
  const std::string prefix = std::string(JETSWARM_BINARY_DIR) + "/node/foxglove";
  REQUIRE(std::system(
              ("bash " + std::string(JETSWARM_SOURCE_DIR) + "/tests/foxglove/npm_install.sh " + prefix).c_str()) == 0);
  zmq::context_t ctx{1};
  bus::Publisher backend(ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound());
  std::atomic<bool> stop{false};
  std::thread bus_thread([&] { publish_poses(backend, stop); });
  struct Join {
    std::atomic<bool>& stop;
    std::thread& t;
    ~Join() {
      stop.store(true);
      t.join();
    }
  } join{stop, bus_thread};

  test::Process fox({SWARM_FOXGLOVE_PATH, "--backend", backend.endpoint(), "--listen", "127.0.0.1:0", "--no-token"});
  const auto url_line = fox.read_line(10s);
  REQUIRE(url_line.has_value());
  REQUIRE(url_line->starts_with("url ws://127.0.0.1:"));
  std::vector<std::string> node_argv = {
      NODE_PATH, std::string(JETSWARM_SOURCE_DIR) + "/tests/foxglove/hostile_test.mjs", url_line->substr(4), prefix};
  if (const char* only = std::getenv("JETSWARM_HOSTILE_ONLY")) node_argv.emplace_back(only);  // to debug one attack
  test::Process node(node_argv);
  std::string output;
  long rss_before_kib = -1;  // with viewer A connected, before the first attack
  std::optional<int> exit_code;
  const double t_start = monotonic_s();
  while (!exit_code && monotonic_s() - t_start < 45.0) {
    while (auto line = node.read_line(20ms)) {
      output += *line + "\n";
      if (*line == "mark big") rss_before_kib = proc_status_kib(fox.pid(), "VmRSS");
    }
    exit_code = node.wait_exit(0ms);
  }
  while (auto line = node.read_line(100ms)) output += *line + "\n";
  const long hwm_kib = proc_status_kib(fox.pid(), "VmHWM");
  const long rss_after_kib = proc_status_kib(fox.pid(), "VmRSS");
  MESSAGE("hostile_test.mjs (" << monotonic_s() - t_start << " s):\n" << output << node.stderr_text());
  REQUIRE(exit_code.has_value());
  CHECK(*exit_code == 0);
  CHECK(output.find("\nok\n") != std::string::npos);

  // The server's memory: its peak (VmHWM) over the whole run. 32 MB: the idle server is about 9 MB and the
  // attacks add well under 1 MB; without the limits these pings alone took it to 48 MB, a status flood of
  // half this one's to 30 MB, and the 20 MB message past 298 MB within 5 s (1.5 GB in the end).
  std::cout << "LIVE|swarm-foxglove RSS|" << mb(rss_before_kib) << " MB before the attacks, peak " << mb(hwm_kib)
            << " MB, " << mb(rss_after_kib) << " MB after\n";
  REQUIRE(hwm_kib > 0);
  CHECK(hwm_kib < 32 * 1024);

  // Each attacker was closed by the server for what it sent (counted once each, whatever the log showed).
  CHECK_FALSE(fox.wait_exit(0ms).has_value());
  ::kill(fox.pid(), SIGTERM);
  REQUIRE(fox.wait_exit(5s).has_value());
  const std::string log = fox.stderr_text();
  MESSAGE("swarm-foxglove:\n" << log);
  CHECK(log.find(" skipped, 4 clients closed for what they sent") != std::string::npos);
  CHECK(log.find("a message over 65536 bytes (closed 1009)") != std::string::npos);

  // The fault table's row (docs/SAFETY.md, scripts/bench-faults): the motors are not involved (the server
  // only reads the bus); the figure is the other viewer's oldest message during the attacks.
  if (const auto at = output.find("FAULT_AGE "); at != std::string::npos)
    std::printf(
        "FAULT_ROW|hostile Foxglove client (a 20 MB message, 60000-deep nesting, status and ping floods)|nothing "
        "needs to: swarm-foxglove only reads the bus; each client is closed, another viewer's oldest message|%.3f "
        "s\n",
        std::stod(output.substr(at + 10)) / 1000.0);
}

// The e-stop through a real swarm-dashboard process and a real swarm-broker while 500 idle
// connections crowd the dashboard: a ZeroMQ subscriber on the broker's backend times the engaged
// cmd/estop from the moment the e-stop's connection is opened (issue 30 item 7).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

// Eigen (through the bus) before httplib.h: its <resolv.h> defines a macro `_res` that breaks Eigen.
#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

using namespace std::chrono_literals;
using namespace jetswarm;

namespace {

// Every engaged cmd/estop the broker delivers, with the time it arrived here.
class EstopWatch {
 public:
  explicit EstopWatch(const std::string& backend) : sub_(ctx_, backend) {
    sub_.subscribe(bus::kEstopTopic);
    thread_ = std::thread([this] { run(); });
  }
  ~EstopWatch() {
    stop_ = true;
    thread_.join();
  }
  EstopWatch(const EstopWatch&) = delete;
  EstopWatch& operator=(const EstopWatch&) = delete;

  // When the engaged e-stop `seq` arrived (waiting at most `timeout_s` for it), or -1.
  double arrival_s(std::uint64_t seq, double timeout_s) const {
    for (const double until = monotonic_s() + timeout_s; monotonic_s() < until; std::this_thread::sleep_for(2ms)) {
      std::lock_guard lock(mutex_);
      for (const auto& [at_s, s] : seen_)
        if (s == seq) return at_s;
    }
    return -1.0;
  }
  bool any() const {
    std::lock_guard lock(mutex_);
    return !seen_.empty();
  }

 private:
  void run() {
    while (!stop_) {
      auto r = sub_.receive(10ms);
      if (!r) continue;
      const double at_s = monotonic_s();
      if (const auto* e = std::get_if<bus::EstopCmd>(&r->message); e && e->engaged()) {
        std::lock_guard lock(mutex_);
        seen_.emplace_back(at_s, e->seq);
      }
    }
  }
  zmq::context_t ctx_{1};
  bus::Subscriber sub_;
  mutable std::mutex mutex_;
  std::vector<std::pair<double, std::uint64_t>> seen_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

int connect_to(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  REQUIRE(fd >= 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  return fd;
}

// `n` connections opened in one burst: a third send nothing, a third the start of a request's
// headers and nothing more, a third one whole keep-alive request (answered, then left idle).
// What a crowd of idle browsers, a slowloris client and a reconnecting page do.
class IdleCrowd {
 public:
  IdleCrowd(int port, int n) {
    for (int i = 0; i < n; ++i) {
      const int fd = connect_to(port);
      fds_.push_back(fd);
      const std::string sent = i % 3 == 0 ? ""
                               : i % 3 == 1
                                   ? "GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Idle: "
                                   : "GET /api/config HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: keep-alive\r\n\r\n";
      if (!sent.empty()) REQUIRE(send(fd, sent.data(), sent.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(sent.size()));
      if (i % 3 != 2) ++unanswered_;
    }
  }
  ~IdleCrowd() {
    for (int fd : fds_) close(fd);
  }
  IdleCrowd(const IdleCrowd&) = delete;
  IdleCrowd& operator=(const IdleCrowd&) = delete;
  // The connections the server has neither answered nor closed (those poll unreadable).
  int waiting() const {
    int n = 0;
    for (int fd : fds_) {
      pollfd p{fd, POLLIN, 0};
      if (poll(&p, 1, 0) == 0) ++n;
    }
    return n;
  }
  int unanswered() const { return unanswered_; }

 private:
  std::vector<int> fds_;
  int unanswered_ = 0;
};

void raise_fd_limit() {
  rlimit r{};
  getrlimit(RLIMIT_NOFILE, &r);
  r.rlim_cur = std::max<rlim_t>(r.rlim_cur, std::min<rlim_t>(r.rlim_max, 4096));
  setrlimit(RLIMIT_NOFILE, &r);
}

// swarm-dashboard on a free loopback port, on the broker's endpoints; port 0 if it did not start.
struct Dashboard {
  test::Process proc;
  int port = 0;
  explicit Dashboard(const test::BrokerProcess& broker)
      : proc({dashboard_path(), "--frontend", broker.frontend, "--backend", broker.backend, "--listen", "127.0.0.1:0",
              "--no-token"}) {
    const auto line = proc.read_line(10s);
    if (line && line->starts_with("url ")) port = std::atoi(line->substr(line->rfind(':') + 1).c_str());
  }
  // SWARM_DASHBOARD_UNDER_TEST names another build's binary: how docs/PERFORMANCE.md measured the old one.
  static std::string dashboard_path() {
    const char* other = std::getenv("SWARM_DASHBOARD_UNDER_TEST");
    return other ? other : SWARM_DASHBOARD_PATH;
  }
};

// The e-stop as the page sends it; its seq, or 0 when no 202 came within 5 s.
std::uint64_t post_estop(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_connection_timeout(5s);
  c.set_read_timeout(5s);
  auto r = c.Post("/api/estop", "{}", "application/json");
  if (!r || r->status != 202) return 0;
  return nlohmann::json::parse(r->body)["seq"].get<std::uint64_t>();
}

}  // namespace

TEST_CASE(
    "500 idle connections delayed the dashboard's e-stop up to 1.16 s: it reaches the broker within 200 ms in every "
    "trial") {
  raise_fd_limit();
  test::BrokerProcess broker(SWARM_BROKER_PATH);
  REQUIRE_FALSE(broker.backend.empty());
  Dashboard dash(broker);
  REQUIRE(dash.port > 0);
  EstopWatch watch(broker.backend);
  // Until the dashboard's publisher and our subscriber both reach the broker (ZeroMQ connects in the
  // background): one e-stop seen on the backend.
  bool connected = false;
  for (const double until = monotonic_s() + 10.0; !connected && monotonic_s() < until;)
    if (const auto seq = post_estop(dash.port)) connected = watch.arrival_s(seq, 0.5) > 0.0;
  REQUIRE(connected);

  constexpr int kConnections = 500;
  constexpr int kTrials = 8;
  double worst_s = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    CAPTURE(trial);
    // A fresh crowd each trial (the dashboard closes silent ones after 2 s). Even trials send the
    // e-stop right behind the burst (the worst case measured: 0.9-1.3 s before the fix), odd ones once
    // the dashboard has taken it all in.
    IdleCrowd crowd(dash.port, kConnections);
    if (trial % 2 == 1) std::this_thread::sleep_for(300ms);
    const double t0 = monotonic_s();
    const std::uint64_t seq = post_estop(dash.port);
    const double answered_s = monotonic_s() - t0;
    REQUIRE(seq != 0);
    const double arrived_s = watch.arrival_s(seq, 5.0);
    REQUIRE(arrived_s > 0.0);
    const double on_bus_s = arrived_s - t0;
    // The condition under test held: every unanswered connection was still open after the e-stop.
    CHECK(crowd.waiting() >= crowd.unanswered());
    std::printf("ESTOP_CROWD|trial %d|%s|on the bus %.1f ms|answered %.1f ms\n", trial,
                trial % 2 == 0 ? "right behind the burst" : "300 ms after it", on_bus_s * 1000.0, answered_s * 1000.0);
    // The requirement itself, 200 ms: measured at most 69 ms (median 16 ms) right behind the burst at
    // a load average of 12 on this 2-core machine, a 3-fold margin at that load (the release stage runs
    // system tests alone); the design it replaces took 0.4-1.3 s here (a thread was made for each
    // connection ahead of the e-stop's), which this bound cannot pass.
    CHECK(on_bus_s < 0.2);
    worst_s = std::max(worst_s, on_bus_s);
  }
  std::printf("ESTOP_CROWD|%d connections|%d trials|worst on the bus %.1f ms\n", kConnections, kTrials,
              worst_s * 1000.0);
  std::fflush(stdout);
  CHECK(dash.proc.running());
}

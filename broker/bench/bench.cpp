// swarm-broker-bench: many simulated robots publish state/<id>/ at a fixed rate on loopback; one
// subscriber (a dashboard's view: every robot) measures publisher-to-subscriber latency. Runs the
// same load through swarm-broker (in-process, its own thread and context) and over direct
// PUB->SUB connections without it, so the broker's own cost is the ratio. Run by scripts/bench-broker.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <memory>
#include <thread>
#include <vector>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/log.hpp"

using namespace jetswarm::bus;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

namespace {

struct Options {
  int robots = 300;
  double rate_hz = 100.0;
  double seconds = 10.0;
  double warmup_s = 0.5;
};

struct Figures {
  std::uint64_t sent = 0;
  std::uint64_t received = 0;  // after warm-up
  std::uint64_t expected = 0;  // sent after warm-up
  double seconds = 0.0;
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;
};

double now_s() { return std::chrono::duration<double>(Clock::now().time_since_epoch()).count(); }

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// Publishes from one PUB socket per robot (sharing the subscriber's context: on 2 cores every
/// extra I/O thread shows in the tail), spreading each robot's sends evenly over the period;
/// the subscriber decodes every message (as a real client would) and records its latency.
using Publishers = std::vector<std::unique_ptr<Publisher>>;

/// Connects one PUB per robot and waits until each one's messages arrive (ZeroMQ's slow joiner),
/// so the measured windows hold only steady-state traffic.
Publishers connect(const Options& o, zmq::context_t& ctx, const std::string& pub_endpoint, Subscriber& sub) {
  Publishers pubs;
  for (int i = 0; i < o.robots; ++i) pubs.push_back(std::make_unique<Publisher>(ctx, pub_endpoint));

  std::vector<bool> seen(static_cast<std::size_t>(o.robots), false);
  int seen_count = 0;
  const auto connect_deadline = Clock::now() + 10s;
  while (seen_count < o.robots && Clock::now() < connect_deadline) {
    for (int i = 0; i < o.robots; ++i) {
      RobotState s;
      s.id = static_cast<std::uint16_t>(i);
      s.stamp_s = now_s();
      pubs[static_cast<std::size_t>(i)]->publish(s);
    }
    while (auto r = sub.receive(5ms)) {
      const auto id = std::get<RobotState>(r->message).id;
      if (!seen[id]) {
        seen[id] = true;
        ++seen_count;
      }
    }
  }
  while (sub.receive(50ms)) {
  }  // drain
  return pubs;
}

/// One measured window of `seconds` after `warmup_s`; latencies are appended to `latencies_us`.
void measure(const Options& o, double seconds, Publishers& pubs, Subscriber& sub, Figures& f,
             std::vector<double>& latencies_us) {
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> expected{0};
  const auto start = Clock::now();
  const auto measure_from =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.warmup_s));
  const auto end = measure_from + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  std::thread sender([&] {
    const double period_s = 1.0 / o.rate_hz;
    const double slot_s = period_s / o.robots;
    RobotState s;
    s.firmware_version = "bench";
    s.mode = Mode::formation;
    std::uint64_t k = 0;  // message index: robot k % N, period k / N
    for (;;) {
      const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(static_cast<double>(k) * slot_s));
      if (due >= end) break;
      // Wake at most every 200 us and send everything due: sleeping per message (33 us apart at
      // 30 kHz) would cost more than the messages.
      if (due > Clock::now()) std::this_thread::sleep_until(std::min(due, Clock::now() + 200us));
      const auto t = Clock::now();
      if (t < due) continue;
      const auto id = static_cast<std::size_t>(k % static_cast<std::uint64_t>(o.robots));
      s.id = static_cast<std::uint16_t>(id);
      s.loop_overruns = k;
      s.stamp_s = std::chrono::duration<double>(t.time_since_epoch()).count();
      pubs[id]->publish(s);
      ++f.sent;
      if (t >= measure_from) expected.fetch_add(1, std::memory_order_relaxed);
      ++k;
    }
    done = true;
  });

  const double measure_from_s = std::chrono::duration<double>(measure_from.time_since_epoch()).count();
  while (!done || Clock::now() < end + 1s) {  // 1 s for stragglers: late is measured, not lost
    auto raw = sub.receive_raw(20ms);
    if (!raw) {
      if (done) break;
      continue;
    }
    const double t = now_s();
    auto d = decode_message(raw->topic.to_string_view(),
                            {static_cast<const std::uint8_t*>(raw->payload.data()), raw->payload.size()});
    if (!d) continue;
    const double stamp = std::get<RobotState>(d.value()).stamp_s;
    if (stamp < measure_from_s) continue;
    latencies_us.push_back((t - stamp) * 1e6);
  }
  sender.join();
  f.expected += expected;
  f.received = latencies_us.size();
  f.seconds += seconds;
}

void summarise(Figures& f, std::vector<double>& latencies_us) {
  f.p50_us = percentile(latencies_us, 0.50);
  f.p99_us = percentile(latencies_us, 0.99);
  f.p999_us = percentile(latencies_us, 0.999);
  f.max_us = latencies_us.empty() ? 0.0 : *std::max_element(latencies_us.begin(), latencies_us.end());
}

void print(const char* name, const Figures& f) {
  std::printf(
      "%-8s %10.0f msg/s  received %llu/%llu (%.3f%%)  p50 %7.1f us  p99 %7.1f us  p99.9 %7.1f us  max %8.1f us\n",
      name, static_cast<double>(f.received) / f.seconds, static_cast<unsigned long long>(f.received),
      static_cast<unsigned long long>(f.expected),
      f.expected ? 100.0 * static_cast<double>(f.received) / static_cast<double>(f.expected) : 0.0, f.p50_us, f.p99_us,
      f.p999_us, f.max_us);
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  int rounds = 5;
  CLI::App app{
      "swarm-broker-bench: latency and throughput of swarm-broker on loopback, beside a direct PUB->SUB link.\n"
      "Each simulated robot has its own PUB socket and publishes state/<id>/ at --rate-hz; one subscriber\n"
      "receives and decodes them all. The broker and direct runs alternate in --rounds windows so both see\n"
      "the same background load. Prints p50/p99/max publisher-to-subscriber latency and messages/s."};
  app.add_option("--robots", o.robots, "simulated robots (one PUB socket each)")
      ->capture_default_str()
      ->check(CLI::Range(1, 2000));
  app.add_option("--rate-hz", o.rate_hz, "state messages per robot per second")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--seconds", o.seconds, "measured duration of each of the two setups, in total")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 25.0));
  app.add_option("--rounds", rounds, "alternating windows per setup")->capture_default_str()->check(CLI::Range(1, 50));
  app.add_option("--warmup", o.warmup_s, "seconds of load before each window is measured")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 5.0));
  CLI11_PARSE(app, argc, argv);
  jetswarm::setup_logging("swarm-broker-bench", "warn");

  jetswarm::broker::BrokerConfig c;
  c.frontend = "tcp://127.0.0.1:*";
  c.backend = "tcp://127.0.0.1:*";
  auto b = jetswarm::broker::Broker::create(c);
  if (!b) {
    std::fprintf(stderr, "swarm-broker-bench: %s\n", b.error().c_str());
    return 1;
  }
  std::atomic<bool> stop{false};
  std::thread broker_thread([&] { b.value()->run(stop); });
  {
    // Publishers and subscribers share one context: on 2 cores every extra I/O thread shows in the tail.
    zmq::context_t ctx(1);
    SocketOptions so;
    so.receive_hwm = 100000;
    Subscriber via_broker_sub(ctx, b.value()->backend_endpoint(), so);
    via_broker_sub.subscribe(kStatePrefix);
    SocketOptions bound = SocketOptions::bound();
    bound.receive_hwm = 100000;
    Subscriber direct_sub(ctx, "tcp://127.0.0.1:*", bound);
    direct_sub.subscribe(kStatePrefix);
    auto via_broker_pubs = connect(o, ctx, b.value()->frontend_endpoint(), via_broker_sub);
    auto direct_pubs = connect(o, ctx, direct_sub.endpoint(), direct_sub);

    std::printf(
        "%d robots x %.0f Hz = %.0f msg/s offered; %d alternating rounds of %.1f s per setup, %.1f s warm-up each\n",
        o.robots, o.rate_hz, o.robots * o.rate_hz, rounds, o.seconds / rounds, o.warmup_s);
    Figures via_broker;
    Figures direct;
    std::vector<double> broker_us;
    std::vector<double> direct_us;
    for (int r = 0; r < rounds; ++r) {
      measure(o, o.seconds / rounds, via_broker_pubs, via_broker_sub, via_broker, broker_us);
      measure(o, o.seconds / rounds, direct_pubs, direct_sub, direct, direct_us);
    }
    summarise(via_broker, broker_us);
    summarise(direct, direct_us);
    print("broker", via_broker);
    print("direct", direct);
    std::printf("ratio    broker/direct: p50 %.2f  p99 %.2f  max %.2f\n", via_broker.p50_us / direct.p50_us,
                via_broker.p99_us / direct.p99_us, via_broker.max_us / direct.max_us);
  }
  stop = true;
  broker_thread.join();
  return 0;
}

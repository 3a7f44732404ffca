// swarm-broker-bench: many simulated robots publish pose/<id>/ (or state/<id>/) at a fixed rate on
// loopback; one subscriber (a dashboard's view: every robot) measures publisher-to-subscriber
// latency. The same load goes, in alternating rounds of one run, through:
//   direct          PUB -> bound SUB, no hop (the floor)
//   proxy           libzmq's zmq_proxy between an XSUB and an XPUB in its own thread (the reference)
//   broker          swarm-broker in this process (its own thread and context)
//   broker-process  the swarm-broker binary as its own process (as in production)
//   proxy-process   zmq_proxy as its own process (this binary with --serve-proxy): broker-process's reference
//   broker+flood    the in-process broker while a client floods latched topics and subscriptions
// and prints p50/p99/p99.9, messages/s and CPU per message. Run by scripts/bench-broker.
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>
#include <vector>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/time.hpp"

using namespace jetswarm::bus;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

namespace {

struct Options {
  int robots = 300;
  double rate_hz = 100.0;
  double seconds = 10.0;
  double warmup_s = 0.5;
  bool pose = true;  // pose/<id>/ (SinglePose); false: state/<id>/ (RobotState)
};

struct Figures {
  std::uint64_t sent = 0;
  std::uint64_t received = 0;  // after warm-up
  std::uint64_t expected = 0;  // sent after warm-up
  double seconds = 0.0;
  double cpu_s = 0.0;         // this process's CPU (all threads) over the measured windows
  double broker_cpu_s = 0.0;  // the broker process's CPU (broker-process only)
  std::uint64_t flood_messages = 0;
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;
  std::vector<double> latencies_us;
  std::vector<double> round_p50_us, round_p99_us;  // each round's own percentiles, in round order
};

double process_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

/// utime + stime of another process, from /proc (0 when unreadable).
double child_cpu_s(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto close = text.rfind(')');
  if (close == std::string::npos) return 0.0;
  std::istringstream fields(text.substr(close + 2));
  std::string f;
  double utime = 0, stime = 0;
  for (int i = 3; fields >> f; ++i) {  // field 3 is the state; 14 utime, 15 stime
    if (i == 14) utime = std::stod(f);
    if (i == 15) {
      stime = std::stod(f);
      break;
    }
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

Message robot_message(const Options& o, std::uint16_t id, double stamp, std::uint64_t k) {
  if (o.pose) {
    SinglePose p;
    p.frame_seq = k;
    p.capture_time_s = stamp;
    p.pose.id = id;
    p.pose.x_m = 1.0;
    p.pose.y_m = 2.0;
    p.pose.quality = 0.9;
    return p;
  }
  RobotState s;
  s.id = id;
  s.stamp_s = stamp;
  s.loop_overruns = k;
  s.firmware_version = "bench";
  s.mode = Mode::formation;
  return s;
}

std::optional<std::pair<std::uint16_t, double>> id_and_stamp(const Message& m) {
  if (const auto* p = std::get_if<SinglePose>(&m)) return std::pair{p->pose.id, p->capture_time_s};
  if (const auto* s = std::get_if<RobotState>(&m)) return std::pair{s->id, s->stamp_s};
  return std::nullopt;
}

using Publishers = std::vector<std::unique_ptr<Publisher>>;

/// The swarm-broker binary in a child process, on ephemeral loopback ports.
class BrokerChild {
 public:
  /// The child prints "frontend EP" and "backend EP" on stdout (swarm-broker --print-endpoints).
  explicit BrokerChild(const std::string& path, std::vector<std::string> args = {}) {
    if (args.empty())
      args = {"--frontend",        "tcp://127.0.0.1:*", "--backend", "tcp://127.0.0.1:*",
              "--print-endpoints", "--log-level",       "warn"};
    args.insert(args.begin(), path);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int out[2];
    if (pipe(out) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      dup2(out[1], 1);
      close(out[0]);
      execv(path.c_str(), argv.data());
      _exit(127);
    }
    close(out[1]);
    FILE* f = fdopen(out[0], "r");
    char line[256];
    for (int i = 0; i < 2 && f && std::fgets(line, sizeof line, f); ++i) {
      std::string l(line);
      if (!l.empty() && l.back() == '\n') l.pop_back();
      if (l.starts_with("frontend ")) frontend = l.substr(9);
      if (l.starts_with("backend ")) backend = l.substr(8);
    }
    if (f) std::fclose(f);
  }
  ~BrokerChild() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  BrokerChild(const BrokerChild&) = delete;
  BrokerChild& operator=(const BrokerChild&) = delete;
  pid_t pid() const { return pid_; }
  std::string frontend, backend;

 private:
  pid_t pid_ = -1;
};

/// libzmq's own proxy, XSUB -> XPUB, in its own thread and context: the reference a broker is
/// measured against. zmq_proxy_steerable, so it can be stopped.
class ZmqProxy {
 public:
  ZmqProxy() {
    xsub_.set(zmq::sockopt::linger, 0);
    xpub_.set(zmq::sockopt::linger, 0);
    xsub_.bind("tcp://127.0.0.1:*");
    xpub_.bind("tcp://127.0.0.1:*");
    frontend = xsub_.get(zmq::sockopt::last_endpoint);
    backend = xpub_.get(zmq::sockopt::last_endpoint);
    control_.bind("inproc://proxy-control");
    thread_ = std::thread([this] {
      zmq::socket_t control(ctx_, zmq::socket_type::sub);
      control.set(zmq::sockopt::subscribe, "");
      control.connect("inproc://proxy-control");
      zmq_proxy_steerable(xsub_.handle(), xpub_.handle(), nullptr, control.handle());
      stopped_ = true;
    });
  }
  ~ZmqProxy() {
    // The control SUB may not have joined yet: repeat until the proxy has stopped.
    while (!stopped_) {
      control_.send(zmq::str_buffer("TERMINATE"), zmq::send_flags::dontwait);
      std::this_thread::sleep_for(10ms);
    }
    thread_.join();
  }
  ZmqProxy(const ZmqProxy&) = delete;
  ZmqProxy& operator=(const ZmqProxy&) = delete;
  std::string frontend, backend;

 private:
  zmq::context_t ctx_{1};
  zmq::socket_t xsub_{ctx_, zmq::socket_type::xsub};
  zmq::socket_t xpub_{ctx_, zmq::socket_type::xpub};
  zmq::socket_t control_{ctx_, zmq::socket_type::pub};
  std::atomic<bool> stopped_{false};
  std::thread thread_;
};

/// --serve-proxy: this process is nothing but zmq_proxy between a bound XSUB and XPUB (one I/O
/// thread, default options, as ZmqProxy), printing its endpoints like swarm-broker --print-endpoints,
/// until SIGTERM. The reference for broker-process: both pay the same process boundary.
int serve_proxy() {
  zmq::context_t ctx(1);
  zmq::socket_t xsub(ctx, zmq::socket_type::xsub), xpub(ctx, zmq::socket_type::xpub);
  xsub.set(zmq::sockopt::linger, 0);
  xpub.set(zmq::sockopt::linger, 0);
  xsub.bind("tcp://127.0.0.1:*");
  xpub.bind("tcp://127.0.0.1:*");
  std::printf("frontend %s\nbackend %s\n", xsub.get(zmq::sockopt::last_endpoint).c_str(),
              xpub.get(zmq::sockopt::last_endpoint).c_str());
  std::fflush(stdout);
  try {
    zmq::proxy(xsub, xpub);  // returns (throws) when SIGTERM interrupts it
  } catch (const zmq::error_t&) {
  }
  return 0;
}

/// swarm-broker in this process, in its own thread.
class InProcessBroker {
 public:
  explicit InProcessBroker(const std::optional<std::string>& state_file) {
    jetswarm::broker::BrokerConfig c;
    c.frontend = "tcp://127.0.0.1:*";
    c.backend = "tcp://127.0.0.1:*";
    c.state_file = state_file;
    auto b = jetswarm::broker::Broker::create(c);
    if (!b) {
      std::fprintf(stderr, "swarm-broker-bench: %s\n", b.error().message.c_str());
      std::exit(1);
    }
    broker_ = std::move(b).value();
    frontend = broker_->frontend_endpoint();
    backend = broker_->backend_endpoint();
    thread_ = std::thread([this] { broker_->run(stop_); });
  }
  ~InProcessBroker() {
    stop_ = true;
    thread_.join();
  }
  InProcessBroker(const InProcessBroker&) = delete;
  InProcessBroker& operator=(const InProcessBroker&) = delete;
  std::string frontend, backend;

 private:
  std::unique_ptr<jetswarm::broker::Broker> broker_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// A hostile client with CURVE off (issue 13 item 5): publishes large valid obstacles, goals and junk
/// cmd/ topics as fast as it can, and subscribes and unsubscribes to cmd/ over and over.
class Flood {
 public:
  Flood(const std::string& frontend, const std::string& backend, double rate)
      : frontend_(frontend), backend_(backend), rate_(rate) {}
  void start() {
    stop_ = false;
    sent_ = 0;
    thread_ = std::thread([this] { run(); });
  }
  std::uint64_t stop() {
    stop_ = true;
    thread_.join();
    return sent_;
  }

 private:
  void run() {
    zmq::context_t ctx(1);
    SocketOptions so;
    so.send_hwm = 1000;
    Publisher pub(ctx, frontend_, so);
    std::vector<zmq::socket_t> subs;
    for (int i = 0; i < 20; ++i) {
      subs.emplace_back(ctx, zmq::socket_type::sub);
      subs.back().set(zmq::sockopt::rcvhwm, 100);
      subs.back().set(zmq::sockopt::linger, 0);
      subs.back().connect(backend_);
    }
    Obstacles big;
    // The largest valid list (6 KB): a longer one is refused, never latched (it was 4000 circles, ~100 KB).
    for (std::size_t i = 0; i < kMaxObstacles; ++i) big.circles.push_back({0.001 * static_cast<double>(i), 1.0, 0.1});
    const auto big_payload = encode(big);
    std::uint64_t k = 0;
    const auto start = Clock::now();
    while (!stop_) {
      big.stamp_s = static_cast<double>(k);
      pub.publish_raw(kObstaclesTopic, big_payload);
      pub.publish(GoalCmd{k, 1.0, 1.0, 0.1});
      pub.publish_raw("cmd/junk" + std::to_string(k % 1000) + "/", big_payload);
      auto& s = subs[k % subs.size()];
      s.set(zmq::sockopt::subscribe, "cmd/");
      s.set(zmq::sockopt::unsubscribe, "cmd/");
      s.set(zmq::sockopt::subscribe, "");
      s.set(zmq::sockopt::unsubscribe, "");
      zmq::message_t m;
      for (auto& d : subs)
        while (d.recv(m, zmq::recv_flags::dontwait)) {
        }
      sent_ += 3;
      ++k;
      // At --flood-rate rounds a second: each two ~100 KB latched-topic messages (about 20 MB/s at the
      // default 100), a goal and four subscription changes, each of which used to trigger a replay.
      std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(static_cast<double>(k) / rate_)));
    }
  }
  std::string frontend_, backend_;
  double rate_;
  std::atomic<bool> stop_{false};
  std::uint64_t sent_ = 0;
  std::thread thread_;
};

/// One setup: its endpoints, its subscriber and one PUB per robot.
struct Setup {
  std::string name;
  std::unique_ptr<Subscriber> sub;
  Publishers pubs;
  pid_t broker_pid = -1;  // broker-process only
  Flood* flood = nullptr;
  Figures figures;
};

/// Connects one PUB per robot and waits until each one's messages arrive (ZeroMQ's slow joiner), so
/// the measured windows hold only steady-state traffic.
bool connect(const Options& o, zmq::context_t& ctx, const std::string& pub_endpoint, Setup& s) {
  for (int i = 0; i < o.robots; ++i) s.pubs.push_back(std::make_unique<Publisher>(ctx, pub_endpoint));
  std::vector<bool> seen(static_cast<std::size_t>(o.robots), false);
  int seen_count = 0;
  const auto connect_deadline = Clock::now() + 20s;
  while (seen_count < o.robots && Clock::now() < connect_deadline) {
    for (int i = 0; i < o.robots; ++i)
      s.pubs[static_cast<std::size_t>(i)]->publish(
          robot_message(o, static_cast<std::uint16_t>(i), jetswarm::monotonic_s(), 0));
    while (auto r = s.sub->receive(5ms)) {
      const auto is = id_and_stamp(r->message);
      if (is && !seen[is->first]) {
        seen[is->first] = true;
        ++seen_count;
      }
    }
  }
  while (s.sub->receive(50ms)) {
  }  // drain
  return seen_count == o.robots;
}

/// One measured window of `seconds` after `warmup_s`; latencies are appended to the setup's figures.
void measure(const Options& o, double seconds, Setup& setup) {
  Figures& f = setup.figures;
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> expected{0};
  if (setup.flood) setup.flood->start();
  const auto start = Clock::now();
  const auto measure_from =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.warmup_s));
  const auto end = measure_from + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  double cpu_from = -1.0, broker_cpu_from = 0.0;
  std::thread sender([&] {
    const double period_s = 1.0 / o.rate_hz;
    const double slot_s = period_s / o.robots;
    std::uint64_t k = 0;  // message index: robot k % N, period k / N
    for (;;) {
      const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(static_cast<double>(k) * slot_s));
      if (due >= end) break;
      // Wake at most every 200 us and send everything due: sleeping per message would cost more
      // than the messages.
      if (due > Clock::now()) std::this_thread::sleep_until(std::min(due, Clock::now() + 200us));
      const auto t = Clock::now();
      if (t < due) continue;
      const auto id = static_cast<std::size_t>(k % static_cast<std::uint64_t>(o.robots));
      setup.pubs[id]->publish(robot_message(o, static_cast<std::uint16_t>(id),
                                            std::chrono::duration<double>(t.time_since_epoch()).count(), k));
      ++f.sent;
      if (t >= measure_from) expected.fetch_add(1, std::memory_order_relaxed);
      ++k;
    }
    done = true;
  });

  const double measure_from_s = std::chrono::duration<double>(measure_from.time_since_epoch()).count();
  while (!done || Clock::now() < end + 1s) {  // 1 s for stragglers: late is measured, not lost
    if (cpu_from < 0 && Clock::now() >= measure_from) {
      cpu_from = process_cpu_s();
      if (setup.broker_pid > 0) broker_cpu_from = child_cpu_s(setup.broker_pid);
    }
    auto raw = setup.sub->receive_raw(20ms);
    if (!raw) {
      if (done) break;
      continue;
    }
    const double t = jetswarm::monotonic_s();
    auto d = decode_message(raw->topic.to_string_view(),
                            {static_cast<const std::uint8_t*>(raw->payload.data()), raw->payload.size()});
    if (!d) continue;
    const auto is = id_and_stamp(d.value());
    if (!is || is->second < measure_from_s) continue;
    f.latencies_us.push_back((t - is->second) * 1e6);
  }
  sender.join();
  if (cpu_from >= 0) f.cpu_s += process_cpu_s() - cpu_from;
  if (setup.broker_pid > 0) f.broker_cpu_s += child_cpu_s(setup.broker_pid) - broker_cpu_from;
  if (setup.flood) f.flood_messages += setup.flood->stop();
  f.expected += expected;
  // This round's own percentiles: a round's ratio to the reference in the same round compares setups under
  // the same few seconds of background load, which the pooled p99 (set by the worst round) does not.
  std::vector<double> round(f.latencies_us.begin() + static_cast<std::ptrdiff_t>(f.received), f.latencies_us.end());
  f.round_p50_us.push_back(percentile(round, 0.50));
  f.round_p99_us.push_back(percentile(round, 0.99));
  f.received = f.latencies_us.size();
  f.seconds += seconds;
}

void summarise(Figures& f) {
  f.p50_us = percentile(f.latencies_us, 0.50);
  f.p99_us = percentile(f.latencies_us, 0.99);
  f.p999_us = percentile(f.latencies_us, 0.999);
  f.max_us = f.latencies_us.empty() ? 0.0 : *std::max_element(f.latencies_us.begin(), f.latencies_us.end());
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  int rounds = 5;
  std::vector<int> robot_counts;
  std::vector<std::string> setups = {"direct", "proxy", "broker", "proxy-process", "broker-process"};
  bool serve_proxy_mode = false;
  std::string broker_path, baseline_path;
  std::string topic = "pose";
  double flood_rate = 100.0;
  CLI::App app{
      "swarm-broker-bench: latency, throughput and CPU of swarm-broker on loopback, beside a direct PUB->SUB\n"
      "link and libzmq's own zmq_proxy. Each simulated robot has its own PUB socket and publishes pose/<id>/\n"
      "(or state/<id>/) at --rate-hz; one subscriber receives and decodes them all. The setups alternate in\n"
      "--rounds windows so all see the same background load."};
  app.add_option("--robots", robot_counts, "simulated robots (one PUB socket each); several: one table per count")
      ->check(CLI::Range(1, 2000));
  app.add_option("--rate-hz", o.rate_hz, "messages per robot per second")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--seconds", o.seconds, "measured duration of each setup, in total")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 60.0));
  app.add_option("--rounds", rounds, "alternating windows per setup")->capture_default_str()->check(CLI::Range(1, 50));
  app.add_option("--warmup", o.warmup_s, "seconds of load before each window is measured")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 5.0));
  app.add_option("--setups", setups,
                 "any of: direct proxy broker proxy-process broker-process broker+flood baseline-process")
      ->capture_default_str();
  app.add_option("--topic", topic, "pose (pose/<id>/, SinglePose) or state (state/<id>/, RobotState)")
      ->capture_default_str()
      ->check(CLI::IsMember({"pose", "state"}));
  app.add_option("--flood-rate", flood_rate, "broker+flood: flood rounds per second (see Flood)")
      ->capture_default_str()
      ->check(CLI::Range(1.0, 100000.0));
  app.add_option("--broker-path", broker_path, "swarm-broker binary (default: next to this one)");
  app.add_option("--baseline-path", baseline_path,
                 "another swarm-broker binary (e.g. an older build) for the baseline-process setup");
  app.add_flag("--serve-proxy", serve_proxy_mode, "run as the proxy-process setup's child (internal)")->group("");
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  if (serve_proxy_mode) return serve_proxy();
  o.pose = topic == "pose";
  if (robot_counts.empty()) robot_counts = {o.robots};
  if (broker_path.empty())
    broker_path = (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "swarm-broker").string();
  jetswarm::setup_logging("swarm-broker-bench", "error");
  // 300 robots x 4 setups: over a thousand sockets and both ends of their TCP connections.
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
    files.rlim_cur = files.rlim_max;
    setrlimit(RLIMIT_NOFILE, &files);
  }
  const auto state_dir = std::filesystem::temp_directory_path() / ("swarm-broker-bench-" + std::to_string(getpid()));
  std::filesystem::create_directories(state_dir);

  for (const int robots : robot_counts) {
    o.robots = robots;
    // Publishers and subscribers share one context: on 2 cores every extra I/O thread shows in the tail.
    zmq::context_t ctx(1);
    ctx.set(zmq::ctxopt::max_sockets, 16384);
    std::unique_ptr<ZmqProxy> proxy;
    std::unique_ptr<InProcessBroker> broker, flooded_broker;
    std::unique_ptr<BrokerChild> child, baseline, proxy_child;
    std::unique_ptr<Flood> flood;
    std::vector<std::unique_ptr<Setup>> all;
    SocketOptions so;
    so.receive_hwm = 100000;
    const std::string prefix = o.pose ? std::string(kPosePrefix) : std::string(kStatePrefix);
    for (const auto& name : setups) {
      auto s = std::make_unique<Setup>();
      s->name = name;
      std::string pub_ep;
      if (name == "direct") {
        SocketOptions bound = SocketOptions::bound();
        bound.receive_hwm = so.receive_hwm;
        s->sub = std::make_unique<Subscriber>(ctx, "tcp://127.0.0.1:*", bound);
        pub_ep = s->sub->endpoint();
      } else {
        std::string sub_ep;
        if (name == "proxy") {
          proxy = std::make_unique<ZmqProxy>();
          pub_ep = proxy->frontend;
          sub_ep = proxy->backend;
        } else if (name == "broker") {
          broker = std::make_unique<InProcessBroker>(std::nullopt);
          pub_ep = broker->frontend;
          sub_ep = broker->backend;
        } else if (name == "broker+flood") {
          flooded_broker = std::make_unique<InProcessBroker>((state_dir / "flood.state").string());
          pub_ep = flooded_broker->frontend;
          sub_ep = flooded_broker->backend;
          flood = std::make_unique<Flood>(pub_ep, sub_ep, flood_rate);
          s->flood = flood.get();
        } else if (name == "proxy-process") {
          proxy_child = std::make_unique<BrokerChild>(std::filesystem::read_symlink("/proc/self/exe").string(),
                                                      std::vector<std::string>{"--serve-proxy"});
          if (proxy_child->frontend.empty()) {
            std::fprintf(stderr, "swarm-broker-bench: could not start the proxy process\n");
            return 1;
          }
          pub_ep = proxy_child->frontend;
          sub_ep = proxy_child->backend;
          s->broker_pid = proxy_child->pid();
        } else if (name == "broker-process" || name == "baseline-process") {
          const auto& path = name == "broker-process" ? broker_path : baseline_path;
          auto& proc = name == "broker-process" ? child : baseline;
          if (path.empty()) {
            std::fprintf(stderr, "swarm-broker-bench: baseline-process needs --baseline-path\n");
            return 2;
          }
          proc = std::make_unique<BrokerChild>(path);
          if (proc->frontend.empty()) {
            std::fprintf(stderr, "swarm-broker-bench: could not start %s\n", path.c_str());
            return 1;
          }
          pub_ep = proc->frontend;
          sub_ep = proc->backend;
          s->broker_pid = proc->pid();
        } else {
          std::fprintf(stderr, "swarm-broker-bench: unknown setup '%s'\n", name.c_str());
          return 2;
        }
        s->sub = std::make_unique<Subscriber>(ctx, sub_ep, so);
      }
      s->sub->subscribe(prefix);
      if (!connect(o, ctx, pub_ep, *s)) {
        std::fprintf(stderr, "swarm-broker-bench: %s: not every robot connected\n", name.c_str());
        return 1;
      }
      all.push_back(std::move(s));
    }

    std::printf(
        "\n%d robots x %.0f Hz = %.0f msg/s offered (%s/<id>/); %d alternating rounds of %.1f s per setup, %.1f s "
        "warm-up each\n",
        o.robots, o.rate_hz, o.robots * o.rate_hz, topic.c_str(), rounds, o.seconds / rounds, o.warmup_s);
    // Each round starts one setup later, so no setup always follows the same one.
    for (int r = 0; r < rounds; ++r)
      for (std::size_t k = 0; k < all.size(); ++k)
        measure(o, o.seconds / rounds, *all[(k + static_cast<std::size_t>(r)) % all.size()]);
    // The reference: zmq_proxy in the same kind of place (this process, or a process of its own).
    const Figures* ref = nullptr;
    const Figures* ref_process = nullptr;
    for (auto& s : all) {
      summarise(s->figures);
      if (s->name == "proxy") ref = &s->figures;
      if (s->name == "proxy-process") ref_process = &s->figures;
    }
    std::printf("(p50,p99/px: against proxy; a *-process setup against proxy-process when it ran)\n");
    std::printf("%-15s %9s %9s %9s %9s %9s %9s %10s %10s\n", "setup", "msg/s", "delivered", "p50 us", "p99 us",
                "p99.9 us", "max us", "cpu us/msg", "p50,p99/px");
    for (auto& s : all) {
      const auto& f = s->figures;
      const Figures* r = s->name.ends_with("-process") && ref_process ? ref_process : ref;
      const double per_msg = f.received ? (f.cpu_s + f.broker_cpu_s) * 1e6 / static_cast<double>(f.received) : 0.0;
      char ratio[32] = "-";
      if (r && r->p50_us > 0 && r->p99_us > 0)
        std::snprintf(ratio, sizeof ratio, "%.2f,%.2f", f.p50_us / r->p50_us, f.p99_us / r->p99_us);
      std::printf("%-15s %9.0f %8.3f%% %9.1f %9.1f %9.1f %9.1f %10.2f %10s\n", s->name.c_str(),
                  static_cast<double>(f.received) / f.seconds,
                  f.expected ? 100.0 * static_cast<double>(f.received) / static_cast<double>(f.expected) : 0.0,
                  f.p50_us, f.p99_us, f.p999_us, f.max_us, per_msg, ratio);
      if (r && r != &f && r->round_p99_us.size() == f.round_p99_us.size()) {
        // The per-round ratios: each round's p50 and p99 against the reference's in the same round.
        std::vector<double> q50, q99;
        for (std::size_t k = 0; k < f.round_p99_us.size(); ++k)
          if (r->round_p50_us[k] > 0 && r->round_p99_us[k] > 0) {
            q50.push_back(f.round_p50_us[k] / r->round_p50_us[k]);
            q99.push_back(f.round_p99_us[k] / r->round_p99_us[k]);
          }
        if (!q99.empty()) {
          const auto [lo, hi] = std::minmax_element(q99.begin(), q99.end());
          const double min99 = *lo, max99 = *hi;
          std::printf("%-15s per round against %s: p50 median %.2f, p99 median %.2f (%.2f..%.2f over %zu rounds)\n", "",
                      r == ref_process ? "proxy-process" : "proxy", percentile(q50, 0.5), percentile(q99, 0.5), min99,
                      max99, q99.size());
        }
      }
      if (f.flood_messages)
        std::printf("%-15s flood: %.0f latched/junk msg/s plus subscribe churn\n", "",
                    static_cast<double>(f.flood_messages) / f.seconds);
      if (s->broker_pid > 0)
        std::printf("%-15s the %s process alone: %.2f us CPU per message\n", "",
                    s->name == "proxy-process" ? "proxy" : "broker",
                    f.received ? f.broker_cpu_s * 1e6 / static_cast<double>(f.received) : 0.0);
    }
    const Setup* plain = nullptr;
    const Setup* flooded = nullptr;
    for (auto& s : all) {
      if (s->name == "broker") plain = s.get();
      if (s->name == "broker+flood") flooded = s.get();
    }
    if (plain && flooded) {
      std::printf("flood/no flood: p50 %.2f  p99 %.2f\n", flooded->figures.p50_us / plain->figures.p50_us,
                  flooded->figures.p99_us / plain->figures.p99_us);
      // For docs/SAFETY.md: nothing has to stop the motors; the figure is how late poses get.
      std::printf(
          "FAULT_ROW|latched-topic and subscription flood (CURVE off)|nothing needs to: poses keep flowing "
          "(%d robots, p99 %.2f ms with the flood, %.2f ms without)|%.3f s\n",
          o.robots, flooded->figures.p99_us / 1000, plain->figures.p99_us / 1000, flooded->figures.p99_us / 1e6);
    }
    std::fflush(stdout);
  }
  std::filesystem::remove_all(state_dir);
  return 0;
}

#include "jetswarm/dashboard/server.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <netinet/in.h>
#include <pthread.h>
#include <sys/resource.h>
#include <sys/socket.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/dashboard/assets.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/model/formation_command.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::dashboard {

using namespace std::chrono_literals;

namespace {

void reply_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  reply_json(res, status, {{"error", message}});
}

// httplib's task queue with one thread per open connection, up to `max_threads` (then connections
// wait in order). httplib's fixed pool let idle or slow connections (each holding a worker for its
// read timeout) queue the e-stop behind them: 200 idle connections delayed it 53.8 s. Threads are
// made on demand with small stacks and end after a few idle seconds.
class ConnectionThreads : public httplib::TaskQueue {
 public:
  explicit ConnectionThreads(std::size_t max_threads) : max_threads_(max_threads) {}
  ~ConnectionThreads() override { shutdown(); }
  ConnectionThreads(const ConnectionThreads&) = delete;
  ConnectionThreads& operator=(const ConnectionThreads&) = delete;

  void enqueue(std::function<void()> fn) override {
    std::unique_lock lock(mutex_);
    jobs_.push_back(std::move(fn));
    if (jobs_.size() <= idle_) {  // an idle thread for each waiting connection (woken, not yet running)
      cond_.notify_one();
      return;
    }
    if (threads_ >= max_threads_) return;  // the next thread to finish takes it
    pthread_attr_t attr;
    pthread_attr_init(&attr);
    pthread_attr_setstacksize(&attr, 1024 * 1024);  // httplib's buffers and std::regex: well within 1 MiB
    pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
    pthread_t thread;
    if (pthread_create(&thread, &attr, &ConnectionThreads::run, this) == 0) {
      ++threads_;
    } else if (threads_ == 0) {
      spdlog::error("cannot start a connection thread: a connection waits");
    }
    pthread_attr_destroy(&attr);
  }

  void shutdown() override {
    std::unique_lock lock(mutex_);
    stopping_ = true;
    cond_.notify_all();
    done_.wait(lock, [this] { return threads_ == 0; });
  }

 private:
  static void* run(void* self) {
    static_cast<ConnectionThreads*>(self)->work();
    return nullptr;
  }
  void work() {
    std::unique_lock lock(mutex_);
    for (;;) {
      if (jobs_.empty()) {
        ++idle_;
        const bool woken =
            cond_.wait_for(lock, std::chrono::seconds(5), [this] { return !jobs_.empty() || stopping_; });
        --idle_;
        if (!woken || jobs_.empty()) break;  // idle for 5 s, or stopping with nothing left
      }
      auto fn = std::move(jobs_.front());
      jobs_.pop_front();
      lock.unlock();
      fn();
      lock.lock();
    }
    if (--threads_ == 0) done_.notify_all();
  }

  const std::size_t max_threads_;
  std::mutex mutex_;
  std::condition_variable cond_;
  std::condition_variable done_;
  std::deque<std::function<void()>> jobs_;
  std::size_t threads_ = 0;
  std::size_t idle_ = 0;
  bool stopping_ = false;
};

// Room for `connections` sockets (and the process's others) in the soft descriptor limit.
void raise_fd_limit(std::size_t connections) {
  rlimit r{};
  if (getrlimit(RLIMIT_NOFILE, &r) != 0) return;
  const rlim_t want = static_cast<rlim_t>(connections) + 256;
  if (r.rlim_cur >= want) return;
  r.rlim_cur = std::min(want, r.rlim_max);
  if (setrlimit(RLIMIT_NOFILE, &r) != 0 || r.rlim_cur < want)
    spdlog::warn("open files limited to {}: fewer than --max-connections {} can be served at once", r.rlim_cur,
                 connections);
}

// httplib 0.11 listens with a backlog of 5 (compiled into Debian's library): a burst of connections,
// or an accept thread kept off the CPU for a moment, overflows it, and each SYN dropped costs its
// client a 1 s retransmission (the e-stop's too). Linux takes a second listen() on a listening socket
// as a new backlog: find our socket by its port and give it room for every connection we serve.
void widen_backlog(int port, int backlog) {
  for (int fd = 0; fd < 1024; ++fd) {
    int listening = 0;
    socklen_t len = sizeof listening;
    if (getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &listening, &len) != 0 || listening == 0) continue;
    sockaddr_storage a{};
    socklen_t alen = sizeof a;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&a), &alen) != 0) continue;
    int bound = -1;
    if (a.ss_family == AF_INET) bound = ntohs(reinterpret_cast<const sockaddr_in*>(&a)->sin_port);
    if (a.ss_family == AF_INET6) bound = ntohs(reinterpret_cast<const sockaddr_in6*>(&a)->sin6_port);
    if (bound == port) {
      if (listen(fd, backlog) != 0) spdlog::warn("cannot widen the listen backlog to {}", backlog);
      return;
    }
  }
  spdlog::warn("listening socket for port {} not found: the listen backlog stays at httplib's 5", port);
}

constexpr std::size_t kMaxCommandBody = 64 * 1024;  // a command body; the e-stop reads none
constexpr std::size_t kMaxReadBody = 1024 * 1024;   // what httplib reads at all (then 413)

}  // namespace

struct Server::Impl {
  httplib::Server http;
  zmq::context_t ctx{1};
  std::unique_ptr<bus::Subscriber> sub;
  std::unique_ptr<bus::Publisher> pub;
};

Server::Server(ServerOptions options)
    : options_(std::move(options)),
      live_(options_.live),
      tracker_(options_.commands),
      impl_(std::make_unique<Impl>()) {}

Server::~Server() {
  stop();
  wait();
}

int Server::port() const { return port_; }

jetswarm::Result<> Server::start() {
  using R = jetswarm::Result<>;
  auto& http = impl_->http;
  const auto connections = static_cast<std::size_t>(options_.max_connections);
  raise_fd_limit(connections);
  http.new_task_queue = [connections] { return new ConnectionThreads(connections); };
  // One request per connection: an idle keep-alive connection would hold a thread for seconds.
  http.set_keep_alive_max_count(1);
  http.set_keep_alive_timeout(2);  // how long a connection may send nothing at all (httplib's default: 5 s)
  http.set_read_timeout(2, 0);
  http.set_write_timeout(2, 0);
  http.set_payload_max_length(kMaxReadBody);  // commands have their own, smaller limit (below)

  // The e-stop is sent as soon as its request line and headers are in, before any body is read
  // (httplib's pre-routing runs before the body; the e-stop needs no token): no body, of any size,
  // can hold it up or have it refused. The handler below only answers with its seq.
  http.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (req.method == "POST" && req.path == "/api/estop") {
      const double t = monotonic_s();
      const delivery::Submitted s =
          tracker_.submit(bus::EstopCmd{0, {bus::new_engage_id()}, {}}, live_.live_robots(t), t);
      spdlog::warn("{} seq {} ENGAGED from {} (to confirm: {})", s.topic, s.seq, req.remote_addr, s.expected.size());
      reply_json(res, 202, {{"seq", s.seq}, {"topic", s.topic}, {"expected", s.expected}});
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  http.Post("/api/estop", [](const httplib::Request&, httplib::Response&) {
    // Answered by the pre-routing handler (res holds its 202); the body, read or not, is ignored.
  });

  auto permit = [this](const httplib::Request& req, httplib::Response& res, Endpoint e) {
    const std::string presented =
        presented_token(req.get_header_value("Authorization"), req.get_param_value("token"), e);
    if (allowed(options_.access, e, presented)) return true;
    res.set_header("WWW-Authenticate", "Bearer realm=\"swarm-dashboard\"");
    reply_error(res, 401,
                !presented.empty()       ? "wrong access token"
                : req.has_param("token") ? "a command takes the token only in the header (Authorization: Bearer ...)"
                                         : "this needs the access token (Authorization: Bearer ...)");
    return false;
  };

  for (const Asset& a : assets()) {
    const std::string path(a.path);
    auto serve = [a](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-cache");
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_content(reinterpret_cast<const char*>(a.data.data()), a.data.size(), std::string(a.content_type));
    };
    http.Get(path, serve);
    if (path == "/index.html") http.Get("/", serve);
    if (path == "/favicon.svg") http.Get("/favicon.ico", serve);  // browsers ask for it regardless
  }

  http.Get("/api/state", [this, permit](const httplib::Request& req, httplib::Response& res) {
    if (!permit(req, res, Endpoint::watch)) return;
    const auto snap = live_.snapshot(monotonic_s());
    res.set_header("Cache-Control", "no-store");
    res.set_content(*snap.json, "application/json");
  });

  http.Get("/api/stream", [this, permit](const httplib::Request& req, httplib::Response& res) {
    if (!permit(req, res, Endpoint::watch)) return;
    if (streams_.fetch_add(1) >= options_.max_streams) {
      streams_.fetch_sub(1);
      reply_error(res, 503, "too many open live streams (--max-streams " + std::to_string(options_.max_streams) + ")");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Accel-Buffering", "no");
    const double period_s = 1.0 / options_.stream_hz;
    auto last_version = std::make_shared<std::uint64_t>(0);
    auto deadline_s = std::make_shared<double>(monotonic_s());
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, period_s, last_version, deadline_s](std::size_t /*offset*/, httplib::DataSink& sink) {
          if (stopping_.load()) return false;
          // Pace first, then take the newest: whatever arrived meanwhile is coalesced into one snapshot.
          const double wait_s = *deadline_s - monotonic_s();
          if (wait_s > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
          const std::uint64_t v = live_.wait_newer(*last_version, 1.0);
          if (stopping_.load()) return false;
          const double start_s = monotonic_s();
          std::string event;
          if (v > *last_version) {
            const auto snap = live_.snapshot(monotonic_s());
            *last_version = snap.version;
            event = "data: " + *snap.json + "\n\n";
          } else {
            event = ": idle\n\n";  // a comment: keeps proxies open and finds a closed browser
          }
          const bool written = sink.write(event.data(), event.size());
          *deadline_s = next_stream_deadline(*deadline_s, start_s, period_s);
          return written;
        },
        [this](bool /*success*/) { streams_.fetch_sub(1); });
  });

  // A command endpoint: access, then parse (4xx and nothing published on any error), then submit.
  auto command = [this, permit](const std::string& path, Endpoint e, auto parse) {
    impl_->http.Post(path, [this, permit, e, parse](const httplib::Request& req, httplib::Response& res) {
      if (!permit(req, res, e)) return;
      if (req.body.size() > kMaxCommandBody) {
        reply_error(res, 413, "a command body is at most " + std::to_string(kMaxCommandBody / 1024) + " KiB");
        return;
      }
      auto checked = parse(req.body);
      if (!checked) {
        reply_error(res, checked.error().status, checked.error().message);
        return;
      }
      const double t = monotonic_s();
      const delivery::Submitted s = tracker_.submit(checked.value(), live_.expected_for(checked.value(), t), t);
      spdlog::info("{} seq {} from {} (to confirm: {})", s.topic, s.seq, req.remote_addr, s.expected.size());
      reply_json(res, 202, {{"seq", s.seq}, {"topic", s.topic}, {"expected", s.expected}});
    });
  };
  using Parsed = Checked<bus::Message>;
  auto as_message = [](auto r) -> Parsed {
    if (!r) return Parsed::failure(r.error());
    return bus::Message(std::move(r).value());
  };
  command("/api/formation", Endpoint::command, [this, as_message](const std::string& body) {
    return as_message(parse_formation(body, live_.known_robots(), options_.limits));
  });
  command("/api/goal", Endpoint::command,
          [this, as_message](const std::string& body) { return as_message(parse_goal(body, options_.limits)); });
  command("/api/path", Endpoint::command,
          [this, as_message](const std::string& body) { return as_message(parse_path(body, options_.limits)); });
  command("/api/params", Endpoint::command,
          [this, as_message](const std::string& body) { return as_message(parse_params(body, options_.limits)); });
  command("/api/resume", Endpoint::command, [this](const std::string&) { return Parsed(live_.resume()); });

  http.Get("/api/commands", [this, permit](const httplib::Request& req, httplib::Response& res) {
    if (!permit(req, res, Endpoint::watch)) return;
    res.set_header("Cache-Control", "no-store");
    res.set_content(tracker_.report_json(monotonic_s()), "application/json");
  });
  http.Get("/api/config", [this](const httplib::Request&, httplib::Response& res) {
    // The live-tunable gains from jetswarm::model's table: the page builds its inputs from these.
    nlohmann::json gains = nlohmann::json::array();
    for (const auto* g : model::live_keys())
      gains.push_back({{"name", g->key},
                       {"unit", g->unit},
                       {"doc", g->doc},
                       {"default", model::default_of(*g)},
                       {"min", g->min},
                       {"min_open", g->min_open},
                       {"max", g->max}});
    nlohmann::json presets = nlohmann::json::array();
    for (const char* p : model::preset_names()) presets.push_back(p);
    reply_json(res, 200,
               {{"token_required", options_.access.token.has_value()},
                {"watch_protected", options_.access.token.has_value() && options_.access.protect_watch},
                {"presets", presets},
                {"gains", gains},
                {"max_speed_mps", options_.limits.max_speed_mps},
                {"max_spacing_m", options_.limits.max_spacing_m}});
  });

  http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) reply_error(res, res.status, res.status == 404 ? "no such page or endpoint" : "error");
  });

  if (options_.port == 0) {
    port_ = http.bind_to_any_port(options_.host);
    if (port_ <= 0) return R::failure("cannot listen on " + options_.host + " (any port)");
  } else {
    if (!http.bind_to_port(options_.host, options_.port))
      return R::failure("cannot listen on " + options_.host + ":" + std::to_string(options_.port) +
                        " (address in use, or not an address of this host)");
    port_ = options_.port;
  }
  widen_backlog(port_, options_.max_connections);
  // Made here, so that a bad endpoint is an error for the caller; the bus thread owns them from now on.
  try {
    bus::SocketOptions so;
    so.receive_hwm = 10000;
    impl_->sub = std::make_unique<bus::Subscriber>(impl_->ctx, options_.backend, so);
    for (std::string_view t :
         {bus::kPosesTopic, bus::kObstaclesTopic, bus::kStatePrefix, bus::kCommandPrefix, bus::kBrokerStatsTopic})
      impl_->sub->subscribe(t);
    // Connected at start and kept: the e-stop goes out on a connection that is long established.
    impl_->pub = std::make_unique<bus::Publisher>(impl_->ctx, options_.frontend);
  } catch (const zmq::error_t& e) {
    return R::failure("bus: " + std::string(e.what()) + " (--frontend " + options_.frontend + ", --backend " +
                      options_.backend + ")");
  }
  bus_thread_ = std::thread([this] { bus_loop(); });
  http_thread_ = std::thread([this] { impl_->http.listen_after_bind(); });
  return {};
}

void Server::bus_loop() {
  bus::Subscriber& sub = *impl_->sub;
  bus::Publisher& pub = *impl_->pub;
  double next_report_s = 0.0;
  while (!stopping_.load()) {
    if (auto r = sub.receive(5ms)) {
      const double t = monotonic_s();
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) tracker_.on_state(*s);
      live_.apply(r->message, t);
    }
    const double t = monotonic_s();
    for (const auto& m : tracker_.due(t)) pub.publish(m);
    if (t >= next_report_s) {
      live_.set_commands_json(tracker_.report_json(t));
      next_report_s = t + 0.05;
    }
  }
}

void Server::stop() {
  if (stopping_.exchange(true)) return;
  live_.stop();
  impl_->http.stop();
}

void Server::wait() {
  if (http_thread_.joinable()) http_thread_.join();
  if (bus_thread_.joinable()) bus_thread_.join();
  impl_->sub.reset();
  impl_->pub.reset();
}

}  // namespace jetswarm::dashboard

#include "jetswarm/dashboard/server.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <nlohmann/json.hpp>

#include "connection_threads.hpp"
#include "door.hpp"
#include "fd_stream.hpp"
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

constexpr std::size_t kMaxCommandBody = 64 * 1024;  // a command body; the e-stop reads none
constexpr std::size_t kMaxReadBody = 1024 * 1024;   // what httplib reads at all (then 413)
constexpr auto kReadTimeout = 2s;                   // a request's next bytes, once it has started
constexpr auto kWriteTimeout = 2s;
constexpr std::size_t kEstopLane = 4;  // e-stop requests served at once, their threads always ready
// The other connections' threads yield the CPU to the e-stop's lane and to the bus thread that sends
// it: 170 requests answered at once behind a burst held the e-stop 40-84 ms at equal priority.
constexpr int kOthersNice = 10;

// httplib's server without its accept loop (the door accepts): parses, routes and answers one request.
class HttpServer : public httplib::Server {
 public:
  // httplib ends a chunked response (a live stream) once its listening socket is invalid: a value no
  // descriptor can have stands for the door's while it serves (httplib only compares it, as we never
  // call its listen() or stop()).
  HttpServer() { svr_sock_ = std::numeric_limits<int>::max(); }
  void stop_streams() { svr_sock_ = INVALID_SOCKET; }
  void serve_one(httplib::Stream& stream) {
    bool closed = false;
    process_request(stream, /*close_connection=*/true, closed, nullptr);
  }
};

// The access rules for one request: true when it may go on; otherwise `res` holds the 401.
bool permit(const AccessPolicy& access, const httplib::Request& req, httplib::Response& res, Endpoint e) {
  const std::string presented = presented_token(req.get_header_value("Authorization"), req.get_param_value("token"), e);
  if (allowed(access, e, presented)) return true;
  res.set_header("WWW-Authenticate", "Bearer realm=\"swarm-dashboard\"");
  reply_error(res, 401,
              !presented.empty()       ? "wrong access token"
              : req.has_param("token") ? "a command takes the token only in the header (Authorization: Bearer ...)"
                                       : "this needs the access token (Authorization: Bearer ...)");
  return false;
}

}  // namespace

struct Server::Impl {
  HttpServer http;
  std::unique_ptr<Door> door;
  // Two sets of threads: the e-stop's lane never waits behind the connections served in the other.
  std::unique_ptr<ConnectionThreads> estop_lane;
  std::unique_ptr<ConnectionThreads> others;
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
  const auto connections = static_cast<std::size_t>(options_.max_connections);
  raise_fd_limit(connections);
  impl_->http.set_payload_max_length(kMaxReadBody);  // commands have their own, smaller limit
  add_estop_route();
  add_asset_routes();
  add_watch_routes();
  add_command_routes();
  add_config_route();
  impl_->http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) reply_error(res, res.status, res.status == 404 ? "no such page or endpoint" : "error");
  });
  // One request per connection (the door closes a connection silent for 2 s, and a thread is
  // only held while a request is read and answered).
  auto door = Door::open({options_.host, options_.port, connections, 2.0});
  if (!door) return R::failure(door.error());
  impl_->door = std::move(door).value();
  port_ = impl_->door->port();
  JETSWARM_TRY(open_bus());
  bus_thread_ = std::thread([this] { bus_loop(); });
  impl_->estop_lane = std::make_unique<ConnectionThreads>(kEstopLane, kEstopLane);
  impl_->others = std::make_unique<ConnectionThreads>(connections, 0, kOthersNice);
  http_thread_ = std::thread([this] { serve_connections(); });
  return {};
}

// The e-stop is sent as soon as its request line and headers are in, before any body is read
// (httplib's pre-routing runs before the body; the e-stop needs no token): no body, of any size,
// can hold it up or have it refused. The handler below only answers with its seq.
void Server::add_estop_route() {
  auto& http = impl_->http;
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
}

// The page's files, compiled in.
void Server::add_asset_routes() {
  for (const Asset& a : assets()) {
    const std::string path(a.path);
    auto serve = [a](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-cache");
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_content(reinterpret_cast<const char*>(a.data.data()), a.data.size(), std::string(a.content_type));
    };
    impl_->http.Get(path, serve);
    if (path == "/index.html") impl_->http.Get("/", serve);
    if (path == "/favicon.svg") impl_->http.Get("/favicon.ico", serve);  // browsers ask for it regardless
  }
}

// What the live view reads: the state, its event stream, the commands' delivery.
void Server::add_watch_routes() {
  auto& http = impl_->http;
  http.Get("/api/state", [this](const httplib::Request& req, httplib::Response& res) {
    if (!permit(options_.access, req, res, Endpoint::watch)) return;
    const auto snap = live_.snapshot(monotonic_s());
    res.set_header("Cache-Control", "no-store");
    res.set_content(*snap.json, "application/json");
  });
  http.Get("/api/stream", [this](const httplib::Request& req, httplib::Response& res) {
    if (!permit(options_.access, req, res, Endpoint::watch)) return;
    if (streams_.fetch_add(1) >= options_.max_streams) {
      streams_.fetch_sub(1);
      reply_error(res, 503, "too many open live streams (--max-streams " + std::to_string(options_.max_streams) + ")");
      return;
    }
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Accel-Buffering", "no");
    const double period_s = 1.0 / options_.stream_hz;
    auto sent = std::make_shared<StreamVersions>();
    auto deadline_s = std::make_shared<double>(monotonic_s());
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, period_s, sent, deadline_s](std::size_t /*offset*/, httplib::DataSink& sink) {
          if (stopping_.load()) return false;
          // A new e-stop word goes out at once, on its own (`event: estop`, a few dozen bytes), never
          // behind the pace of the snapshots (issue 34: a page behind on 100-robot snapshots showed
          // the e-stop 9 s late). Until the grid's next step nothing else wakes the stream.
          const auto estop_event = [this, sent](double now_s) {
            const EstopWord w = live_.estop_word(now_s);
            sent->estop = w.version;
            return "event: estop\ndata: " + w.json + "\n\n";
          };
          const double wait_s = *deadline_s - monotonic_s();
          StreamVersions seen = live_.wait_newer(*sent, std::max(0.0, wait_s), /*state_too=*/false);
          if (stopping_.load()) return false;
          if (seen.estop > sent->estop) {
            const std::string event = estop_event(monotonic_s());
            return sink.write(event.data(), event.size());
          }
          // Then the newest snapshot: whatever arrived meanwhile is coalesced into one.
          seen = live_.wait_newer(*sent, 1.0, /*state_too=*/true);
          if (stopping_.load()) return false;
          const double start_s = monotonic_s();
          std::string event;
          if (seen.state > sent->state) {
            const auto snap = live_.snapshot(start_s);
            // The word this snapshot holds goes first when it is new: an e-stop is never first seen
            // in a snapshot, the page's slow path.
            if (snap.estop.version > sent->estop) event = estop_event(start_s);
            sent->state = snap.version;
            event += "data: " + *snap.json + "\n\n";
          } else if (seen.estop > sent->estop) {
            event = estop_event(start_s);  // the snapshot on the next call (its deadline has passed)
            return sink.write(event.data(), event.size());
          } else {
            event = ": idle\n\n";  // a comment: keeps proxies open and finds a closed browser
          }
          const bool written = sink.write(event.data(), event.size());
          *deadline_s = next_stream_deadline(*deadline_s, start_s, period_s);
          return written;
        },
        [this](bool /*success*/) { streams_.fetch_sub(1); });
  });
  http.Get("/api/commands", [this](const httplib::Request& req, httplib::Response& res) {
    if (!permit(options_.access, req, res, Endpoint::watch)) return;
    res.set_header("Cache-Control", "no-store");
    res.set_content(tracker_.report_json(monotonic_s()), "application/json");
  });
}

// The command endpoints: access, then parse (4xx and nothing published on any error), then submit.
void Server::add_command_routes() {
  auto command = [this](const std::string& path, Endpoint e, auto parse) {
    impl_->http.Post(path, [this, e, parse](const httplib::Request& req, httplib::Response& res) {
      if (!permit(options_.access, req, res, e)) return;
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
}

// The live-tunable gains from jetswarm::model's table (the page builds its inputs from these), the
// presets and the limits.
void Server::add_config_route() {
  impl_->http.Get("/api/config", [this](const httplib::Request&, httplib::Response& res) {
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
}

// Made in start(), so that a bad endpoint is an error for the caller; the bus thread owns them from then on.
jetswarm::Result<> Server::open_bus() {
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
    return jetswarm::Result<>::failure("bus: " + std::string(e.what()) + " (--frontend " + options_.frontend +
                                       ", --backend " + options_.backend + ")");
  }
  return {};
}

void Server::serve_connections() {
  auto serve = [this](int fd) {
    {
      FdStream stream(fd, kReadTimeout, kWriteTimeout);
      impl_->http.serve_one(stream);
    }
    shutdown(fd, SHUT_RDWR);
    close(fd);
    impl_->door->closed();
  };
  impl_->door->run([this, serve](int fd) { impl_->estop_lane->enqueue([serve, fd] { serve(fd); }); },
                   [this, serve](int fd) { impl_->others->enqueue([serve, fd] { serve(fd); }); });
  // Stopped: the requests being served end (streams see stopping_), then their threads.
  impl_->estop_lane->shutdown();
  impl_->others->shutdown();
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
  impl_->http.stop_streams();
  if (impl_->door) impl_->door->stop();
}

void Server::wait() {
  if (http_thread_.joinable()) http_thread_.join();
  if (bus_thread_.joinable()) bus_thread_.join();
  impl_->sub.reset();
  impl_->pub.reset();
}

}  // namespace jetswarm::dashboard

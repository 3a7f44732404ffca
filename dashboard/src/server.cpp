#include "jetswarm/dashboard/server.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <nlohmann/json.hpp>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/control/formation.hpp"
#include "jetswarm/dashboard/assets.hpp"

namespace jetswarm::dashboard {

using namespace std::chrono_literals;

namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

void reply_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), "application/json");
}

void reply_error(httplib::Response& res, int status, const std::string& message) {
  reply_json(res, status, {{"error", message}});
}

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

bus::Result<bus::Ok> Server::start() {
  using R = bus::Result<bus::Ok>;
  auto& http = impl_->http;
  const auto workers = static_cast<std::size_t>(options_.max_streams + options_.spare_workers);
  http.new_task_queue = [workers] { return new httplib::ThreadPool(workers); };
  // One request per connection: an idle keep-alive connection would hold a worker for seconds.
  http.set_keep_alive_max_count(1);
  http.set_read_timeout(2, 0);
  http.set_write_timeout(2, 0);
  http.set_payload_max_length(64 * 1024);

  auto presented = [](const httplib::Request& req) {
    return presented_token(req.get_header_value("Authorization"), req.get_param_value("token"));
  };
  auto permit = [this, presented](const httplib::Request& req, httplib::Response& res, Endpoint e) {
    if (allowed(options_.access, e, presented(req))) return true;
    res.set_header("WWW-Authenticate", "Bearer realm=\"swarm-dashboard\"");
    reply_error(
        res, 401,
        presented(req).empty() ? "this needs the access token (Authorization: Bearer ...)" : "wrong access token");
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
    const auto snap = live_.snapshot(now_s());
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
    auto last_sent_s = std::make_shared<double>(0.0);
    res.set_chunked_content_provider(
        "text/event-stream",
        [this, period_s, last_version, last_sent_s](std::size_t /*offset*/, httplib::DataSink& sink) {
          if (stopping_.load()) return false;
          // Pace first, then take the newest: whatever arrived meanwhile is coalesced into one snapshot.
          const double wait_s = *last_sent_s + period_s - now_s();
          if (wait_s > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
          const std::uint64_t v = live_.wait_newer(*last_version, 1.0);
          if (stopping_.load()) return false;
          std::string event;
          if (v > *last_version) {
            const auto snap = live_.snapshot(now_s());
            *last_version = snap.version;
            event = "data: " + *snap.json + "\n\n";
          } else {
            event = ": idle\n\n";  // a comment: keeps proxies open and finds a closed browser
          }
          *last_sent_s = now_s();
          return sink.write(event.data(), event.size());
        },
        [this](bool /*success*/) { streams_.fetch_sub(1); });
  });

  // A command endpoint: access, then parse (4xx and nothing published on any error), then submit.
  auto command = [this, permit](const std::string& path, Endpoint e, auto parse) {
    impl_->http.Post(path, [this, permit, e, parse](const httplib::Request& req, httplib::Response& res) {
      if (!permit(req, res, e)) return;
      auto checked = parse(req.body);
      if (!checked) {
        reply_error(res, checked.error().status, checked.error().message);
        return;
      }
      const double t = now_s();
      const Submitted s = tracker_.submit(std::move(checked).value(), live_.live_robots(t), t);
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
  // The e-stop takes no body: whatever is sent, it stops.
  command("/api/estop", Endpoint::estop, [](const std::string&) { return Parsed(bus::EstopCmd{0, true}); });
  command("/api/resume", Endpoint::command, [](const std::string&) { return Parsed(bus::EstopCmd{0, false}); });

  http.Get("/api/commands", [this, permit](const httplib::Request& req, httplib::Response& res) {
    if (!permit(req, res, Endpoint::watch)) return;
    res.set_header("Cache-Control", "no-store");
    res.set_content(tracker_.report_json(now_s()), "application/json");
  });
  http.Get("/api/config", [this](const httplib::Request&, httplib::Response& res) {
    nlohmann::json gains = nlohmann::json::array();
    for (const auto& g : gain_keys()) gains.push_back(g.key);
    nlohmann::json presets = nlohmann::json::array();
    for (const char* p : control::preset_names()) presets.push_back(p);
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
  return bus::Ok{};
}

void Server::bus_loop() {
  bus::Subscriber& sub = *impl_->sub;
  bus::Publisher& pub = *impl_->pub;
  double next_report_s = 0.0;
  while (!stopping_.load()) {
    if (auto r = sub.receive(5ms)) {
      const double t = now_s();
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) tracker_.on_state(*s);
      live_.apply(r->message, t);
    }
    const double t = now_s();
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

// The dashboard's HTTP surface with a real server on an ephemeral loopback port. The bus is faked
// without a broker: the test binds the sockets the dashboard connects to, so it sees exactly what
// the dashboard publishes, and three fake robots echo the commands' seq numbers.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

// Eigen (through the bus) before httplib.h: its <resolv.h> defines a macro `_res` that breaks Eigen.
#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/dashboard/server.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/time.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

using namespace std::chrono_literals;
using namespace jetswarm;
using nlohmann::json;

namespace {

const std::string kToken = "test-token-0123456789";
// Every endpoint that publishes a command.
const std::vector<std::string> kCommandPaths = {"/api/goal", "/api/formation", "/api/path", "/api/params",
                                                "/api/resume"};

// Robots 1..3 on a bus of their own: publish their state at 50 Hz, echo every command they receive.
class FakeSwarm {
 public:
  FakeSwarm()
      : states_(ctx_, "tcp://127.0.0.1:*", bus::SocketOptions::bound()),
        commands_(ctx_, "tcp://127.0.0.1:*", bus::SocketOptions::bound()) {
    commands_.subscribe(bus::kCommandPrefix);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeSwarm() {
    stop_ = true;
    thread_.join();
  }
  std::string backend() const { return states_.endpoint(); }     // the dashboard reads here
  std::string frontend() const { return commands_.endpoint(); }  // ... and publishes here
  std::vector<bus::Message> received() const {
    std::lock_guard lock(mutex_);
    return received_;
  }
  void clear() {
    std::lock_guard lock(mutex_);
    received_.clear();
  }
  // Published on the backend from the swarm's thread (its socket's), as a broker would pass it on.
  void inject(bus::Message m) {
    std::lock_guard lock(mutex_);
    injected_.push_back(std::move(m));
  }
  std::atomic<bool> echo{true};

 private:
  void run() {
    bus::CommandSeqs echoed;
    while (!stop_) {
      while (auto r = commands_.receive(0ms)) {
        std::lock_guard lock(mutex_);
        received_.push_back(r->message);
        if (!echo) continue;
        test::echo_seq(echoed, r->message);
      }
      {
        std::lock_guard lock(mutex_);
        for (const auto& m : injected_) states_.publish(m);
        injected_.clear();
      }
      for (int id : {1, 2, 3}) {
        bus::RobotState s;
        s.id = static_cast<std::uint16_t>(id);
        s.pose = {static_cast<double>(id), 1.0, 0.0};
        s.pose_age_s = 0.03;
        s.echoed = echoed;
        s.group = "";  // members of the default group (as every robot was before groups)
        states_.publish(s);
      }
      std::this_thread::sleep_for(20ms);
    }
  }
  zmq::context_t ctx_{1};
  bus::Publisher states_;
  bus::Subscriber commands_;
  mutable std::mutex mutex_;
  std::vector<bus::Message> received_;
  std::vector<bus::Message> injected_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

struct Fixture {
  FakeSwarm swarm;
  std::unique_ptr<dashboard::Server> server;
  std::unique_ptr<httplib::Client> http;

  explicit Fixture(bool protect_watch = false, int max_connections = 1024, double stream_hz = 30.0) {
    dashboard::ServerOptions o;
    o.stream_hz = stream_hz;
    o.max_connections = max_connections;
    o.frontend = swarm.frontend();
    o.backend = swarm.backend();
    o.port = 0;
    o.access.token = kToken;
    o.access.protect_watch = protect_watch;
    o.max_streams = 3;
    server = std::make_unique<dashboard::Server>(o);
    const auto started = server->start();
    REQUIRE_MESSAGE(started, (started ? "" : started.error().message));
    http = std::make_unique<httplib::Client>("127.0.0.1", server->port());
    http->set_connection_timeout(2s);
    http->set_read_timeout(5s);
    // Until the dashboard has heard all three robots (ZeroMQ connects in the background).
    const double until = monotonic_s() + 10.0;
    while (monotonic_s() < until) {
      auto r = http->Get("/api/state", auth());
      if (r && r->status == 200 && json::parse(r->body)["robots"].size() == 3) return;
      std::this_thread::sleep_for(50ms);
    }
    FAIL("the dashboard did not hear the three fake robots within 10 s");
  }
  static httplib::Headers auth(const std::string& token = kToken) { return {{"Authorization", "Bearer " + token}}; }
  httplib::Result post(const std::string& path, const std::string& body, const httplib::Headers& headers = auth()) {
    return http->Post(path.c_str(), headers, body, "application/json");
  }
  // Nothing went out: the server published nothing and the robots received nothing (given 300 ms to arrive).
  void check_nothing_published() {
    std::this_thread::sleep_for(300ms);
    CHECK(server->published() == 0);
    CHECK(swarm.received().empty());
  }
  // The command's status once it is no longer pending (or "pending" after 5 s).
  std::string await_status(std::uint64_t seq) {
    const double until = monotonic_s() + 5.0;
    while (monotonic_s() < until) {
      auto r = http->Get("/api/commands", auth());
      REQUIRE(r);
      for (const auto& c : json::parse(r->body))
        if (c["seq"] == seq && c["status"] != "pending") return c["status"];
      std::this_thread::sleep_for(50ms);
    }
    return "pending";
  }
};

// A raw socket with one GET on it, for holding event streams open.
struct RawStream {
  int fd = -1;
  explicit RawStream(int port, const std::string& path = "/api/stream") {
    fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    const std::string req = "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    REQUIRE(send(fd, req.data(), req.size(), 0) == static_cast<ssize_t>(req.size()));
    timeval tv{0, 200000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawStream() { close(fd); }
  // Everything received within `seconds`.
  std::string read_for(double seconds) {
    std::string text;
    const double until = monotonic_s() + seconds;
    char buf[65536];
    while (monotonic_s() < until) {
      const ssize_t n = recv(fd, buf, sizeof buf, 0);
      if (n > 0) text.append(buf, static_cast<std::size_t>(n));
      if (n == 0) break;
    }
    return text;
  }
};

// `n` connections, a third idle (nothing sent), two thirds slow: each has sent the start of a request
// and then, from a thread of the test, one more header byte every 0.5 s (so no read timeout ever
// closes it), for at most `seconds`. What a slowloris client or a crowd of idle browsers does.
class SlowConnections {
 public:
  SlowConnections(int port, int n, double seconds) {
    rlimit r{};
    getrlimit(RLIMIT_NOFILE, &r);
    r.rlim_cur = std::max<rlim_t>(r.rlim_cur, std::min<rlim_t>(r.rlim_max, 4096));
    setrlimit(RLIMIT_NOFILE, &r);
    // Trickling from the start: a connection made first must not time out while the others are made.
    trickle_ = std::thread([this, seconds] {
      const double until = monotonic_s() + seconds;
      while (!stop_ && monotonic_s() < until) {
        {
          std::lock_guard lock(mutex_);
          for (int fd : fds_) send(fd, "x", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
        }
        for (int k = 0; k < 50 && !stop_; ++k) std::this_thread::sleep_for(10ms);
      }
    });
    for (int i = 0; i < n; ++i) {
      const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      REQUIRE(fd >= 0);
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(static_cast<std::uint16_t>(port));
      a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
      // A third idle (nothing sent: the server closes them after its 2 s timeout), a third in the
      // middle of a request's headers, a third in the middle of a body they never finish.
      std::lock_guard lock(mutex_);
      if (i % 3 == 0) {
        idle_.push_back(fd);
        continue;
      }
      const std::string start = i % 3 == 1 ? "GET /api/state HTTP/1.1\r\nX-Slow: "
                                           : "POST /api/goal HTTP/1.1\r\nContent-Length: 60000\r\nX-Slow: ";
      REQUIRE(send(fd, start.data(), start.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(start.size()));
      fds_.push_back(fd);
    }
    made_s = monotonic_s();
  }
  ~SlowConnections() {
    stop_ = true;
    trickle_.join();
    for (int fd : fds_) close(fd);
    for (int fd : idle_) close(fd);
  }
  SlowConnections(const SlowConnections&) = delete;
  SlowConnections& operator=(const SlowConnections&) = delete;
  // How many the server has not closed (a closed one polls readable: EOF, or an error reply).
  int still_open() const {
    std::lock_guard lock(mutex_);
    int open = 0;
    for (const auto* set : {&fds_, &idle_})
      for (int fd : *set) {
        pollfd p{fd, POLLIN, 0};
        if (poll(&p, 1, 0) == 0) ++open;
      }
    return open;
  }
  std::size_t slow() const { return fds_.size(); }
  double made_s = 0.0;

 private:
  mutable std::mutex mutex_;
  std::vector<int> fds_;   // slow: trickling
  std::vector<int> idle_;  // idle: nothing sent
  std::atomic<bool> stop_{false};
  std::thread trickle_;
};

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("the page and its assets are served from the binary, with their content types") {
  Fixture f;
  auto page = f.http->Get("/");
  REQUIRE(page);
  CHECK(page->status == 200);
  CHECK(page->get_header_value("Content-Type").starts_with("text/html"));
  CHECK(page->body.find("E-STOP") != std::string::npos);
  auto js = f.http->Get("/app.js");
  REQUIRE(js);
  CHECK(js->get_header_value("Content-Type").starts_with("text/javascript"));
  auto missing = f.http->Get("/nothing-here");
  REQUIRE(missing);
  CHECK(missing->status == 404);
}

TEST_CASE("commands without the token, or with a wrong one, get 401 and publish nothing") {
  Fixture f;
  f.swarm.clear();
  const std::string goal = R"({"x_m": 1, "y_m": 2, "speed_mps": 0.1})";
  for (const auto& headers : {httplib::Headers{}, Fixture::auth("wrong-token-000")}) {
    for (const std::string& path : kCommandPaths) {
      CAPTURE(path);
      auto r = f.post(path, goal, headers);
      REQUIRE(r);
      CHECK(r->status == 401);
      CHECK(json::parse(r->body)["error"].get<std::string>().find("token") != std::string::npos);
    }
  }
  f.check_nothing_published();
}

TEST_CASE(
    "the dashboard accepted ?token= on every command endpoint: a token only in the URL gets 401, nothing published") {
  Fixture f;
  f.swarm.clear();
  const std::string goal = R"({"x_m": 1, "y_m": 2, "speed_mps": 0.1})";
  for (const std::string& path : kCommandPaths) {
    CAPTURE(path);
    // As a cross-origin HTML form would send it: no preflight, no header, the token in the action URL.
    auto r = f.http->Post((path + "?token=" + kToken).c_str(), httplib::Headers{}, goal,
                          "application/x-www-form-urlencoded");
    REQUIRE(r);
    CHECK(r->status == 401);
    CHECK(json::parse(r->body)["error"].get<std::string>().find("header") != std::string::npos);
  }
  f.check_nothing_published();
}

TEST_CASE("malformed bodies, unknown robots and out-of-range numbers get 4xx with a message, nothing published") {
  Fixture f;
  f.swarm.clear();
  struct Case {
    std::string path, body;
    int status;
  };
  const std::vector<Case> cases = {
      {"/api/goal", "{not json", 400},
      {"/api/goal", R"({"x_m": 1, "y_m": 2})", 400},
      {"/api/goal", R"({"x_m": 1, "y_m": 2, "speed_mps": 50})", 422},
      {"/api/goal", R"({"x_m": 1e9, "y_m": 2, "speed_mps": 0.1})", 422},
      {"/api/path", R"({"waypoints": "here", "speed_mps": 0.1})", 400},
      {"/api/params", R"({"params": {"k_l_per_s": -1}})", 422},
      {"/api/params", R"({"params": {"max_speed": 1}})", 422},
      {"/api/formation", R"({"leader": 9, "preset": "column", "spacing_m": 0.3})", 422},
      {"/api/formation", R"({"leader": 1, "preset": "column", "spacing_m": 0})", 422},
      {"/api/formation", R"({"leader": 1, "followers": [{"id": 8, "law": "lpsi", "leaders": [1], "l_m": [0.2],
                            "psi_rad": 0}]})",
       422},
  };
  for (const auto& c : cases) {
    CAPTURE(c.path);
    CAPTURE(c.body);
    auto r = f.post(c.path, c.body);
    REQUIRE(r);
    CHECK(r->status == c.status);
    const json j = json::parse(r->body, nullptr, false);
    REQUIRE(j.is_object());
    CHECK_FALSE(j["error"].get<std::string>().empty());
  }
  auto big = f.post("/api/goal", std::string(100 * 1024, ' '));  // beyond the 64 KiB body limit
  REQUIRE(big);
  CHECK(big->status == 413);
  f.check_nothing_published();
}

TEST_CASE("the e-stop needs no token, goes out at once and is confirmed by every robot") {
  Fixture f;
  f.swarm.clear();
  const double t0 = monotonic_s();
  auto r = f.post("/api/estop", "", {});
  REQUIRE(r);
  REQUIRE(r->status == 202);
  const auto reply = json::parse(r->body);
  CHECK(reply["topic"] == "cmd/estop");
  CHECK(reply["expected"] == json::array({1, 2, 3}));
  const auto seq = reply["seq"].get<std::uint64_t>();
  // On the bus within 100 ms of the request (the bus thread polls every 5 ms).
  bool seen = false;
  double seen_after_s = 0.0;
  while (!seen && monotonic_s() - t0 < 2.0) {
    for (const auto& m : f.swarm.received())
      if (const auto* e = std::get_if<bus::EstopCmd>(&m); e && e->seq == seq && e->engaged()) seen = true;
    seen_after_s = monotonic_s() - t0;
    std::this_thread::sleep_for(2ms);
  }
  REQUIRE(seen);
  CHECK(seen_after_s < 0.1);
  CHECK(f.await_status(seq) == "confirmed");
  // Resume: the token, then engaged = false.
  auto denied = f.post("/api/resume", "", {});
  REQUIRE(denied);
  CHECK(denied->status == 401);
  auto resumed = f.post("/api/resume", "");
  REQUIRE(resumed);
  REQUIRE(resumed->status == 202);
  CHECK(f.await_status(json::parse(resumed->body)["seq"].get<std::uint64_t>()) == "confirmed");
}

TEST_CASE("a valid goal and a preset formation are published and confirmed by every robot") {
  Fixture f;
  auto r = f.post("/api/goal", R"({"x_m": 1.5, "y_m": 2.5, "speed_mps": 0.12})");
  REQUIRE(r);
  REQUIRE(r->status == 202);
  CHECK(f.await_status(json::parse(r->body)["seq"].get<std::uint64_t>()) == "confirmed");
  auto form = f.post("/api/formation", R"({"leader": 1, "preset": "triangle", "spacing_m": 0.3})");
  REQUIRE(form);
  CHECK(form->status == 202);
}

TEST_CASE(
    "the stream: at most 30 snapshots a second however fast the bus is, 503 beyond the cap, e-stop still served") {
  Fixture f;
  RawStream first(f.server->port());
  const std::string one_second = first.read_for(1.0);
  CHECK(one_second.find("text/event-stream") != std::string::npos);
  const auto events = count(one_second, "\ndata: ");
  MESSAGE(events << " snapshots in 1 s while the fake robots publish 150 states/s");
  CHECK(events >= 10);  // generous: a loaded CI machine
  CHECK(events <= 32);  // 30 Hz and a little slack for the first
  // Fill the allowed streams; the next one is refused, and the e-stop still gets through at once.
  RawStream second(f.server->port());
  RawStream third(f.server->port());
  CHECK(second.read_for(0.3).find("data: ") != std::string::npos);
  CHECK(third.read_for(0.3).find("data: ") != std::string::npos);
  RawStream fourth(f.server->port());
  CHECK(fourth.read_for(0.5).starts_with("HTTP/1.1 503"));
  const double t0 = monotonic_s();
  auto r = f.post("/api/estop", "", {});
  REQUIRE(r);
  CHECK(r->status == 202);
  CHECK(monotonic_s() - t0 < 0.5);
}

// The events of an event stream's text: [type ("message" for a snapshot), data], in order; the comments dropped.
std::vector<std::pair<std::string, json>> stream_events(const std::string& text) {
  std::vector<std::pair<std::string, json>> out;
  std::size_t at = text.find("\r\n\r\n");  // after the headers; chunk sizes are lines without a colon
  std::string type = "message";
  while (at != std::string::npos && at < text.size()) {
    const std::size_t end = text.find('\n', at);
    if (end == std::string::npos) break;
    std::string line = text.substr(at, end - at);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.starts_with("event: ")) type = line.substr(7);
    if (line.starts_with("data: ")) {
      json data = json::parse(line.substr(6), nullptr, false);
      if (!data.is_discarded()) out.emplace_back(type, std::move(data));  // not one cut off by the read's end
      type = "message";
    }
    at = end + 1;
  }
  return out;
}

// The e-stop word's "engaged" in an e-stop event or in a snapshot; null when it holds none.
json engaged_in(const std::pair<std::string, json>& event) {
  const json& word = event.first == "estop" ? event.second : event.second.value("estop", json(nullptr));
  return word.is_object() ? word.value("engaged", json(nullptr)) : json(nullptr);
}

TEST_CASE("the stream: a new e-stop word goes out at once in an event of its own, ahead of every snapshot holding it") {
  // One snapshot a second: an e-stop that waited for the next one would wait up to a second.
  Fixture f(false, 1024, 1.0);
  RawStream stream(f.server->port());
  std::string text = stream.read_for(1.2);
  const auto before = stream_events(text);
  REQUIRE_FALSE(before.empty());
  CHECK(before.back().first == "message");
  CHECK(before.back().second["estop"].is_null());  // no e-stop word heard yet

  const auto engage = bus::new_engage_id();
  const double t0 = monotonic_s();
  f.swarm.inject(bus::EstopCmd{7, {engage}, {}});  // a broker's word: engaged
  double estop_after_s = -1.0;
  while (monotonic_s() - t0 < 3.0 && estop_after_s < 0) {
    text += stream.read_for(0.01);
    if (text.find("event: estop") != std::string::npos) estop_after_s = monotonic_s() - t0;
  }
  text += stream.read_for(1.5);  // and the next snapshots
  MESSAGE("the e-stop event " << estop_after_s << " s after the word was published (snapshots at 1 Hz)");
  const auto events = stream_events(text);
  // The first event to hold the engaged word is the e-stop's own, and every snapshot from then on agrees.
  std::size_t first_engaged = events.size();
  for (std::size_t i = 0; i < events.size() && first_engaged == events.size(); ++i) {
    if (engaged_in(events[i]) == true) first_engaged = i;
  }
  REQUIRE(first_engaged < events.size());
  CHECK(events[first_engaged].first == "estop");
  const json& word = events[first_engaged].second;
  CHECK(word["seq"] == 7);
  CHECK(word["engages"] == 1);
  std::size_t snapshots_after = 0;
  for (std::size_t i = first_engaged + 1; i < events.size(); ++i)
    if (events[i].first == "message") {
      ++snapshots_after;
      CHECK(engaged_in(events[i]) == true);
      // The page keeps the newer word by this version, whichever way it came.
      CHECK(events[i].second["estop"].value("version", 0U) >= word["version"].get<std::uint64_t>());
    }
  CHECK(snapshots_after >= 1);

  // The release: the next word, again first in an event of its own.
  f.swarm.inject(bus::EstopCmd{8, {}, {engage}});
  std::string rest;
  for (int k = 0; k < 300 && rest.find("event: estop") == std::string::npos; ++k) rest += stream.read_for(0.01);
  const auto released = stream_events("\r\n\r\n" + rest);
  REQUIRE_FALSE(released.empty());
  std::size_t first_released = released.size();
  for (std::size_t i = 0; i < released.size() && first_released == released.size(); ++i) {
    if (engaged_in(released[i]) == false) first_released = i;
  }
  REQUIRE(first_released < released.size());
  CHECK(released[first_released].first == "estop");
  CHECK(released[first_released].second["version"].get<std::uint64_t>() > word["version"].get<std::uint64_t>());
}

TEST_CASE("with --protect-watch the stream and state need the token (also as ?token= for EventSource)") {
  Fixture f(true);
  auto anon = f.http->Get("/api/state");
  REQUIRE(anon);
  CHECK(anon->status == 401);
  auto q = f.http->Get(("/api/state?token=" + kToken).c_str());
  REQUIRE(q);
  CHECK(q->status == 200);
  RawStream denied(f.server->port());
  CHECK(denied.read_for(0.3).starts_with("HTTP/1.1 401"));
  auto page = f.http->Get("/");  // the page itself carries no data
  REQUIRE(page);
  CHECK(page->status == 200);
  auto stop = f.post("/api/estop", "", {});  // and the e-stop stays open to anyone
  REQUIRE(stop);
  CHECK(stop->status == 202);
}

TEST_CASE(
    "200 idle connections delayed the dashboard's e-stop 53.8 s: with 500 slow ones open it is answered at once") {
  Fixture f;
  f.swarm.clear();
  constexpr int kConnections = 500;
  const double t_start = monotonic_s();
  SlowConnections crowd(f.server->port(), kConnections, 60.0);
  MESSAGE(kConnections << " connections made in " << (crowd.made_s - t_start) * 1000.0 << " ms");
  std::this_thread::sleep_for(300ms);  // the server has accepted them and is reading them
  const int open = crowd.still_open();
  MESSAGE(open << " of " << kConnections << " idle or slow connections open when the e-stop is sent");
  // The condition under test really holds (the idle third may already be timing out on a loaded machine).
  REQUIRE(open >= static_cast<int>(crowd.slow()));

  httplib::Client anyone("127.0.0.1", f.server->port());
  anyone.set_connection_timeout(5s);
  anyone.set_read_timeout(5s);
  const double t0 = monotonic_s();
  auto r = anyone.Post("/api/estop", "", "application/json");
  const double answered_s = monotonic_s() - t0;
  REQUIRE(r);
  CHECK(r->status == 202);
  const auto seq = json::parse(r->body)["seq"].get<std::uint64_t>();
  bool sent = false;
  for (const double until = monotonic_s() + 2.0; !sent && monotonic_s() < until; std::this_thread::sleep_for(2ms))
    for (const auto& m : f.swarm.received())
      if (const auto* e = std::get_if<bus::EstopCmd>(&m); e && e->seq == seq && e->engaged()) sent = true;
  CHECK(sent);
  MESSAGE("e-stop answered in " << answered_s * 1000.0 << " ms with " << crowd.still_open() << " connections open");
  // The requirement is 200 ms. Asserted: 1 s, five times that for a loaded two-core CI machine; the
  // fixed pool this replaces took 500 / 16 workers x 2 s read timeout, about a minute (here: the
  // client's 5 s read timeout).
  CHECK(answered_s < 1.0);
  CHECK(crowd.still_open() >= static_cast<int>(crowd.slow()));
  std::printf(
      "FAULT_ROW|e-stop from the dashboard (500 idle connections open)|every robot's e-stop (sent as its "
      "request's headers arrive)|%.4f s\n",
      answered_s);
  std::fflush(stdout);
}

TEST_CASE(
    "at --max-connections the longest-silent connection is closed to make room: an e-stop gets past 16 idle ones") {
  Fixture f(false, 16);
  std::vector<int> idle;
  for (int i = 0; i < 16; ++i) {
    const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(f.server->port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    idle.push_back(fd);
    std::this_thread::sleep_for(5ms);  // accepted in this order: the first is the longest silent
  }
  std::this_thread::sleep_for(100ms);
  auto r = f.post("/api/estop", "", {});
  REQUIRE(r);
  CHECK(r->status == 202);
  auto closed = [](int fd) {
    pollfd p{fd, POLLIN, 0};
    char c;
    return poll(&p, 1, 500) == 1 && recv(fd, &c, 1, MSG_DONTWAIT) == 0;
  };
  CHECK(closed(idle.front()));  // made room for the e-stop's connection
  CHECK_FALSE(closed(idle.back()));
  for (int fd : idle) close(fd);
}

TEST_CASE("a dashboard e-stop with a body over 64 KiB got 413 and was not sent: the body is ignored, the e-stop sent") {
  Fixture f;
  f.swarm.clear();
  auto r = f.post("/api/estop", std::string(100 * 1024, 'x'), {});
  REQUIRE(r);
  CHECK(r->status == 202);
  const auto seq = json::parse(r->body)["seq"].get<std::uint64_t>();
  CHECK(f.await_status(seq) == "confirmed");
  // Even a body beyond what the server reads at all: the e-stop went out when its headers arrived
  // (the reply may be a 413 or a reset connection, so only the bus is checked).
  f.swarm.clear();
  f.post("/api/estop", std::string(3 * 1024 * 1024, 'x'), {});
  bool sent = false;
  for (const double until = monotonic_s() + 2.0; !sent && monotonic_s() < until; std::this_thread::sleep_for(5ms))
    for (const auto& m : f.swarm.received())
      if (const auto* e = std::get_if<bus::EstopCmd>(&m); e && e->engaged()) sent = true;
  CHECK(sent);
}

TEST_CASE("groups: the snapshot shows each robot's group, a command's group is checked and published") {
  Fixture f;
  auto bad = f.post("/api/goal", R"({"x_m": 1, "y_m": 2, "speed_mps": 0.1, "group": "a b"})");
  REQUIRE(bad);
  CHECK(bad->status == 422);
  CHECK(bad->body.find("group") != std::string::npos);
  auto twice = f.post("/api/formation", R"({"leader": 1, "preset": "column", "spacing_m": 0.3, "members": [2, 2]})");
  REQUIRE(twice);
  CHECK(twice->status == 400);
  // A group no robot shows: nobody to confirm it (the fake robots are in the default group).
  auto red = f.post("/api/goal", R"({"x_m": 1, "y_m": 2, "speed_mps": 0.1, "group": "red"})");
  REQUIRE(red);
  REQUIRE(red->status == 202);
  CHECK(json::parse(red->body)["expected"].empty());
  auto form = f.post("/api/formation",
                     R"({"leader": 1, "preset": "column", "spacing_m": 0.3, "group": "red", "members": [3]})");
  REQUIRE(form);
  REQUIRE(form->status == 202);
  CHECK(json::parse(form->body)["expected"] == json::array({1, 3}));  // the formation's members
  // On the bus, each command names the group it was posted for (what the robots filter on).
  const auto red_goal = json::parse(red->body)["seq"].get<std::uint64_t>();
  const auto red_form = json::parse(form->body)["seq"].get<std::uint64_t>();
  bool goal_seen = false;
  bool form_seen = false;
  for (const double until = monotonic_s() + 5.0; monotonic_s() < until && !(goal_seen && form_seen);) {
    for (const auto& m : f.swarm.received()) {
      if (const auto* g = std::get_if<bus::GoalCmd>(&m); g && g->seq == red_goal) goal_seen = g->group == "red";
      if (const auto* c = std::get_if<bus::FormationCmd>(&m); c && c->seq == red_form)
        form_seen = c->group == "red" && c->members == std::vector<std::uint16_t>{3};
    }
    std::this_thread::sleep_for(20ms);
  }
  CHECK(goal_seen);
  CHECK(form_seen);
  auto state = f.http->Get("/api/state", Fixture::auth());
  REQUIRE(state);
  CHECK(json::parse(state->body)["robots"][0]["group"] == "");
}

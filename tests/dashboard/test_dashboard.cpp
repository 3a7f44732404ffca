// jetswarm_dashboard without a browser or a socket: what a request may carry, who may send it, and
// how the live state coalesces (commands' confirmation: tests/delivery).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/dashboard/access.hpp"
#include "jetswarm/dashboard/live_state.hpp"
#include "jetswarm/dashboard/validate.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/model/formation_command.hpp"

using namespace jetswarm;
using namespace jetswarm::dashboard;
using nlohmann::json;

namespace {

const std::vector<int> kRobots{1, 2, 3};
const Limits kLimits;

template <class T>
int status_of(const Checked<T>& r) {
  return r ? 0 : r.error().status;
}
template <class T>
std::string message_of(const Checked<T>& r) {
  return r ? "" : r.error().message;
}

bus::RobotState state(int id, double x, double y, double heading) {
  bus::RobotState s;
  s.id = static_cast<std::uint16_t>(id);
  s.pose = {x, y, heading};
  s.mode = bus::Mode::formation;
  return s;
}

}  // namespace

TEST_CASE("a goal inside the bounds becomes a GoalCmd, malformed or out of range is a 4xx naming the field") {
  const auto ok = parse_goal(R"({"x_m": 5.8, "y_m": 8.0, "speed_mps": 0.12})", kLimits);
  REQUIRE(ok);
  CHECK(ok->x_m == 5.8);
  CHECK(ok->y_m == 8.0);
  CHECK(ok->speed_mps == 0.12);

  CHECK(status_of(parse_goal("{\"x_m\": 1,", kLimits)) == 400);
  CHECK(status_of(parse_goal("[1, 2]", kLimits)) == 400);
  CHECK(message_of(parse_goal(R"({"x_m": 1, "speed_mps": 0.1})", kLimits)).find("y_m") != std::string::npos);
  CHECK(status_of(parse_goal(R"({"x_m": "1", "y_m": 1, "speed_mps": 0.1})", kLimits)) == 400);
  CHECK(status_of(parse_goal(R"({"x_m": 1e6, "y_m": 1, "speed_mps": 0.1})", kLimits)) == 422);
  CHECK(status_of(parse_goal(R"({"x_m": 1, "y_m": 1, "speed_mps": 0})", kLimits)) == 422);
  CHECK(status_of(parse_goal(R"({"x_m": 1, "y_m": 1, "speed_mps": 3})", kLimits)) == 422);  // > max_speed 1
  CHECK(message_of(parse_goal(R"({"x_m": 1, "y_m": 1, "speed_mps": -1})", kLimits)).find("speed_mps") !=
        std::string::npos);
}

TEST_CASE("a path needs at least one [x, y] waypoint within the bounds") {
  const auto ok = parse_path(R"({"waypoints": [[1, 2], {"x_m": 3, "y_m": 4}], "speed_mps": 0.1})", kLimits);
  REQUIRE(ok);
  REQUIRE(ok->waypoints.size() == 2);
  CHECK(ok->waypoints[1].y_m == 4.0);
  CHECK(status_of(parse_path(R"({"waypoints": [], "speed_mps": 0.1})", kLimits)) == 400);
  CHECK(status_of(parse_path(R"({"waypoints": [[1]], "speed_mps": 0.1})", kLimits)) == 400);
  CHECK(status_of(parse_path(R"({"waypoints": [[1, 2000]], "speed_mps": 0.1})", kLimits)) == 422);
  CHECK(
      message_of(parse_path(R"({"waypoints": [[1, 2], [1, 2000]], "speed_mps": 0.1})", kLimits)).find("waypoints[1]") !=
      std::string::npos);
}

TEST_CASE("params: only the gains the firmware knows, each finite and within its bounds") {
  const auto ok = parse_params(R"({"params": {"k_l_per_s": 1.5, "ki_l_per_s2": 0}})", kLimits);
  REQUIRE(ok);
  CHECK(ok->params.size() == 2);
  CHECK(status_of(parse_params(R"({"params": {"k_l_per_s": 0}})", kLimits)) == 422);  // must be > 0
  CHECK(status_of(parse_params(R"({"params": {"ki_l_per_s2": -0.1}})", kLimits)) == 422);
  CHECK(status_of(parse_params(R"({"params": {"k_l_per_s": 1e9}})", kLimits)) == 422);
  CHECK(message_of(parse_params(R"({"params": {"tracking.k9": 1}})", kLimits)).find("unknown parameter") !=
        std::string::npos);
  CHECK(status_of(parse_params(R"({"params": {}})", kLimits)) == 400);
  CHECK(status_of(parse_params(R"({"params": {"k_l_per_s": null}})", kLimits)) == 400);
}

TEST_CASE("robots took any positive gain: the dashboard refuses 1e308, and each gain's bounds are the table's") {
  CHECK(status_of(parse_params(R"({"params": {"k_l_per_s": 1e308}})", kLimits)) == 422);
  CHECK(message_of(parse_params(R"({"params": {"k_l_per_s": 1e308}})", kLimits)).find("k_l_per_s") !=
        std::string::npos);
  for (const auto* g : model::live_keys()) {
    CAPTURE(g->key);
    auto body = [&](double v) { return json{{"params", {{std::string(g->key), v}}}}.dump(); };
    CHECK(parse_params(body(g->max), kLimits));
    CHECK(status_of(parse_params(body(g->max * 1.001), kLimits)) == 422);
    CHECK(static_cast<bool>(parse_params(body(g->min), kLimits)) == !g->min_open);
    CHECK(status_of(parse_params(body(g->min - 0.001), kLimits)) == 422);
  }
}

TEST_CASE("formation: a preset checked with the firmware's own expansion, for robots heard on the bus") {
  const auto ok = parse_formation(R"({"leader": 1, "preset": "triangle", "spacing_m": 0.3})", kRobots, kLimits);
  REQUIRE(ok);
  CHECK(ok->leader_id == 1);
  CHECK(ok->preset == "triangle");
  CHECK(ok->followers.empty());
  CHECK(message_of(parse_formation(R"({"leader": 7, "preset": "column", "spacing_m": 0.3})", kRobots, kLimits))
            .find("unknown robot 7") != std::string::npos);
  CHECK(status_of(parse_formation(R"({"leader": 1, "preset": "hexagon", "spacing_m": 0.3})", kRobots, kLimits)) == 422);
  CHECK(status_of(parse_formation(R"({"leader": 1, "preset": "column", "spacing_m": -1})", kRobots, kLimits)) == 422);
  // triangle needs exactly three robots: with two heard it is refused here, not by the robots
  const std::vector<int> two{1, 2};
  CHECK(message_of(parse_formation(R"({"leader": 1, "preset": "triangle", "spacing_m": 0.3})", two, kLimits))
            .find("exactly 3") != std::string::npos);
  CHECK(status_of(parse_formation(R"({"leader": 1})", kRobots, kLimits)) == 400);  // neither
  CHECK(status_of(parse_formation(R"({"leader": 1, "preset": "column", "spacing_m": 0.3, "followers": []})", kRobots,
                                  kLimits)) == 400);  // both
}

TEST_CASE("formation: explicit followers, with leader counts, laws, sides and the graph checked") {
  const char* paper = R"({"leader": 1, "followers": [
      {"id": 2, "law": "lpsi", "leaders": [1], "l_m": [0.15], "psi_rad": 2.365, "frame": "leader"},
      {"id": 3, "law": "ll", "leaders": [1, 2], "l_m": [0.15, 0.296], "side": 1}]})";
  const auto ok = parse_formation(paper, kRobots, kLimits);
  REQUIRE(ok);
  REQUIRE(ok->followers.size() == 2);
  CHECK(ok->followers[1].law == bus::FormationLaw::l_l);
  CHECK(ok->followers[1].leaders == std::vector<std::uint16_t>{1, 2});

  auto with = [](const std::string& follower) {
    return parse_formation(R"({"leader": 1, "followers": [)" + follower + "]}", kRobots, kLimits);
  };
  CHECK(status_of(with(R"({"id": 2, "law": "ll", "leaders": [1], "l_m": [0.2]})")) == 400);
  CHECK(status_of(with(R"({"id": 2, "law": "lpsi", "leaders": [1], "l_m": [0], "psi_rad": 0})")) == 422);
  CHECK(status_of(with(R"({"id": 2, "law": "lpsi", "leaders": [1], "l_m": [0.2], "psi_rad": 9})")) == 422);
  CHECK(status_of(with(R"({"id": 3, "law": "ll", "leaders": [1, 2], "l_m": [0.2, 0.2], "side": 0})")) == 422);
  CHECK(message_of(with(R"({"id": 9, "law": "lpsi", "leaders": [1], "l_m": [0.2], "psi_rad": 0})"))
            .find("followers[0]: unknown robot 9") != std::string::npos);
  CHECK(status_of(with(R"({"id": 2, "law": "warp", "leaders": [1], "l_m": [0.2]})")) == 400);
  // the leader cannot follow (control::validate)
  CHECK(status_of(with(R"({"id": 1, "law": "lpsi", "leaders": [2], "l_m": [0.2], "psi_rad": 0})")) == 422);
}

TEST_CASE("access: commands need the token, the e-stop never does, watching only when protected") {
  AccessPolicy open_watch{std::string("s3cret-token"), false};
  CHECK(allowed(open_watch, Endpoint::estop, ""));
  CHECK(allowed(open_watch, Endpoint::asset, ""));
  CHECK(allowed(open_watch, Endpoint::watch, ""));
  CHECK_FALSE(allowed(open_watch, Endpoint::command, ""));
  CHECK_FALSE(allowed(open_watch, Endpoint::command, "s3cret-tokeN"));
  CHECK_FALSE(allowed(open_watch, Endpoint::command, "s3cret-token-and-more"));
  CHECK(allowed(open_watch, Endpoint::command, "s3cret-token"));

  AccessPolicy closed{std::string("s3cret-token"), true};
  CHECK_FALSE(allowed(closed, Endpoint::watch, ""));
  CHECK(allowed(closed, Endpoint::watch, "s3cret-token"));
  CHECK(allowed(closed, Endpoint::estop, ""));

  AccessPolicy none{std::nullopt, false};  // --no-token
  CHECK(allowed(none, Endpoint::command, ""));

  CHECK(presented_token("Bearer abc123", "", Endpoint::command) == "abc123");
  CHECK(presented_token("", "fromquery", Endpoint::watch) == "fromquery");
  CHECK(presented_token("Basic abc", "", Endpoint::watch) == "");
  CHECK_FALSE(check_token("short", "--token"));
  CHECK_FALSE(check_token("has a space", "--token"));
  CHECK(check_token("  long-enough\n", "--token").value() == "long-enough");
  CHECK(read_token_file("/nonexistent/token").error().message.find("/nonexistent/token") != std::string::npos);
}

TEST_CASE("the dashboard accepted ?token= on every command endpoint: only the header authorises a command") {
  CHECK(presented_token("", "s3cret-token", Endpoint::command).empty());
  CHECK(presented_token("", "s3cret-token", Endpoint::estop).empty());
  CHECK(presented_token("Bearer s3cret-token", "other", Endpoint::command) == "s3cret-token");
  CHECK(presented_token("", "s3cret-token", Endpoint::watch) == "s3cret-token");  // EventSource has no headers
}

TEST_CASE("live state coalesces: a burst of messages is one new version, the snapshot holds only the newest") {
  LiveState live;
  const auto v0 = live.version();
  for (int k = 0; k < 1000; ++k) {
    bus::Poses p;
    p.frame_seq = static_cast<std::uint64_t>(k);
    p.robots = {{1, 0.001 * k, 2.0, 0.0, 1.0, false}};
    live.apply(p, 10.0 + 0.001 * k);
  }
  // A stream that woke once sees the newest state, not a backlog of 1000.
  CHECK(live.wait_newer(v0, 0.1) > v0);
  const auto snap = live.snapshot(11.0);
  const json j = json::parse(*snap.json);
  REQUIRE(j["robots"].size() == 1);
  CHECK(j["robots"][0]["pose"]["x_m"].get<double>() == doctest::Approx(0.999));
  // The same version is served from the cache: every stream shares one string.
  CHECK(live.snapshot(11.0).json == snap.json);
  CHECK(live.messages_applied() == 1000);
}

TEST_CASE("live state: the e-stop word's version moves only when the word changes, and a waiting stream wakes for it") {
  LiveState live;
  const auto w0 = live.estop_word(10.0);
  CHECK(w0.json == "null");  // no e-stop word heard yet
  bus::RobotState s;
  s.id = 1;
  live.apply(s, 10.0);
  CHECK(live.estop_word(10.0).version == w0.version);  // a state without an engage changes nothing
  const StreamVersions seen{live.version(), w0.version};
  const auto engage = bus::new_engage_id();
  live.apply(bus::EstopCmd{5, {engage}, {}}, 10.1);
  // A stream waiting for the e-stop only (between two snapshots) wakes for it.
  const auto woke = live.wait_newer(seen, 0.5, /*state_too=*/false);
  CHECK(woke.estop > w0.version);
  const auto w1 = live.estop_word(10.1);
  const json j1 = json::parse(w1.json);
  CHECK(j1["engaged"] == true);
  CHECK(j1["seq"] == 5);
  CHECK(j1["version"] == w1.version);
  // Repeats of the same word (the broker's, every 0.2 s) and other states: the same version.
  live.apply(bus::EstopCmd{5, {engage}, {}}, 10.3);
  live.apply(s, 10.3);
  CHECK(live.estop_word(10.3).version == w1.version);
  // The snapshot holds the same word, with its version.
  const auto snap = live.snapshot(10.3);
  CHECK(snap.estop.version == w1.version);
  CHECK(json::parse(*snap.json)["estop"] == j1);
  // Released: a new version, engaged false.
  live.apply(bus::EstopCmd{6, {}, {engage}}, 10.4);
  const auto w2 = live.estop_word(10.4);
  CHECK(w2.version > w1.version);
  CHECK(json::parse(w2.json)["engaged"] == false);
}

TEST_CASE("docs/DASHBOARD.md's preset list is the firmware's table, the one /api/config sends the page") {
  std::ifstream in(std::string(JETSWARM_SOURCE_DIR) + "/docs/DASHBOARD.md");
  REQUIRE(in);
  std::stringstream text;
  text << in.rdbuf();
  const std::string doc = text.str();
  const auto from = doc.find("<!-- presets -->"), to = doc.find("<!-- /presets -->");
  REQUIRE(from != std::string::npos);
  REQUIRE(to != std::string::npos);
  const std::string list = doc.substr(from, to - from);
  std::vector<std::string> documented;
  const std::regex name("`([a-z_]+)`");
  for (auto it = std::sregex_iterator(list.begin(), list.end(), name); it != std::sregex_iterator(); ++it)
    documented.push_back((*it)[1]);
  const std::vector<std::string> table(model::preset_names().begin(), model::preset_names().end());
  CHECK(documented == table);
}

TEST_CASE("live state: link age, battery unknown as null, set points and distances of the formation") {
  LiveOptions o;
  o.offset_d_m = 0.05;
  LiveState live(o);
  // Leader 1 at the origin heading +x; robot 2 should be l = 0.2 behind (psi = pi, leader frame).
  bus::Poses p;
  p.robots = {{1, 0.0, 0.0, 0.0, 1.0, false}, {2, -0.3, 0.0, 0.0, 1.0, false}};
  live.apply(p, 100.0);
  live.apply(state(1, 0.0, 0.0, 0.0), 100.0);
  bus::FormationCmd f;
  f.seq = 5;
  f.leader_id = 1;
  f.followers.push_back({2, bus::FormationLaw::l_psi, {1}, {0.2}, kPi, bus::BearingFrame::leader, 1});
  live.apply(f, 100.0);
  const json j = json::parse(*live.snapshot(101.0).json);
  const auto& r1 = j["robots"][0];
  CHECK(r1["link"] == "stale");  // 1 s without state
  CHECK(r1["battery_v"].is_null());
  CHECK(j["robots"][1]["link"] == "none");  // pose only, no state yet
  const auto& sp = j["formation"]["setpoints"];
  REQUIRE(sp.size() == 1);
  // Offset point at (-0.2, 0) => axle centre d behind it.
  CHECK(sp[0]["x_m"].get<double>() == doctest::Approx(-0.25));
  CHECK(sp[0]["y_m"].get<double>() == doctest::Approx(0.0));
  const auto& d = j["formation"]["distances"];
  REQUIRE(d.size() == 1);
  CHECK(d[0]["set_m"].get<double>() == doctest::Approx(0.2));
  CHECK(d[0]["l_m"].get<double>() == doctest::Approx(0.25));  // offset point of 2 at -0.25
}

TEST_CASE("live state: a robot in the external task shows its mode and its newest step's age, null outside it") {
  LiveState live(LiveOptions{});
  auto s1 = state(1, 0.0, 0.0, 0.0);
  s1.mode = bus::Mode::external;
  s1.command_age_s = 0.03;
  s1.echoed.external = 9;
  live.apply(s1, 100.0);
  live.apply(state(2, 1.0, 0.0, 0.0), 100.0);
  const json j = json::parse(*live.snapshot(100.1).json);
  const auto& r1 = j["robots"][0];
  CHECK(r1["mode"] == "external");
  CHECK(r1["command_age_s"].get<double>() == doctest::Approx(0.03));
  CHECK(r1["echoed"]["external"] == 9);
  CHECK(j["robots"][1]["command_age_s"].is_null());
}

TEST_CASE("the snapshot kept only the last formation heard: each group's newest formation, goal and path stay") {
  LiveState live;
  bus::Poses p;
  p.robots = {{1, 0.0, 0.0, 0.0, 1.0, false},
              {2, -0.3, 0.0, 0.0, 1.0, false},
              {5, 3.0, 0.0, kPi, 1.0, false},
              {6, 3.3, 0.0, kPi, 1.0, false}};
  live.apply(p, 100.0);
  auto column = [](std::uint64_t seq, int leader, int member, const std::string& group) {
    bus::FormationCmd f;
    f.seq = seq;
    f.leader_id = static_cast<std::uint16_t>(leader);
    f.preset = "column";
    f.spacing_m = 0.3;
    f.group = group;
    f.members = {static_cast<std::uint16_t>(member)};
    return f;
  };
  live.apply(column(1, 1, 2, "east"), 100.0);
  live.apply(column(2, 5, 6, "west"), 100.0);
  live.apply(bus::GoalCmd{3, 14.0, 0.0, 0.08, "east"}, 100.0);
  live.apply(bus::GoalCmd{4, 0.0, 0.0, 0.08, "west"}, 100.0);
  live.apply(bus::PathCmd{5, {{1.0, 1.0}, {2.0, 2.0}}, 0.1, "east"}, 100.0);
  // A newer formation of east replaces east's only.
  live.apply(column(6, 2, 1, "east"), 100.0);
  const json j = json::parse(*live.snapshot(100.1).json);
  REQUIRE(j["formations"].size() == 2);
  CHECK(j["formations"][0]["group"] == "east");
  CHECK(j["formations"][0]["seq"] == 6);
  CHECK(j["formations"][0]["leader_id"] == 2);
  CHECK(j["formations"][1]["group"] == "west");
  CHECK(j["formations"][1]["seq"] == 2);
  // Each with its own set points around its own leader, over its members only (not every robot seen,
  // as the firmware takes a group's preset): west's follower 6 behind leader 5 (heading -x).
  REQUIRE(j["formations"][0]["setpoints"].size() == 1);
  CHECK(j["formations"][0]["setpoints"][0]["id"] == 1);
  REQUIRE(j["formations"][1]["setpoints"].size() == 1);
  CHECK(j["formations"][1]["setpoints"][0]["id"] == 6);
  CHECK(j["formations"][1]["setpoints"][0]["x_m"].get<double>() > 3.0);
  CHECK(j["formation"]["seq"] == 6);  // the newest of all, as before groups
  REQUIRE(j["tasks"].size() == 2);
  CHECK(j["tasks"][0]["group"] == "east");
  CHECK(j["tasks"][0]["task"] == "path");  // east's path came after its goal
  CHECK(j["tasks"][0]["goal"]["seq"] == 3);
  CHECK(j["tasks"][1]["group"] == "west");
  CHECK(j["tasks"][1]["task"] == "goal");
  CHECK(j["tasks"][1]["goal"]["x_m"].get<double>() == 0.0);
  CHECK(j["task"] == "path");  // the newest task of all
}

TEST_CASE("the stream was paced from the end of each send and fell below 30 Hz: its sends keep a fixed grid") {
  const double period = 1.0 / 30.0;
  // Each send costs 5 ms after it starts (a 100-robot snapshot made and written); the stream wakes
  // on time. Paced from each send's end that was 1 / (33.3 + 5 ms) = 26 a second; on the grid, 30.
  double deadline = 0.0;
  int sends = 0;
  for (double now = 0.0;;) {
    now = std::max(now, deadline);  // sleeps until the deadline
    if (now > 1.0 - 1e-6) break;    // sends that start within the first second
    const double start = now;
    ++sends;
    now += 0.005;
    deadline = next_stream_deadline(deadline, start, period);
  }
  CHECK(sends == 30);
  // A late wake-up (2 ms) stays on the grid; a start a period late or more (the stream waited for
  // news) starts the grid again from it: the next send a full period later, no burst.
  CHECK(next_stream_deadline(1.0, 1.002, period) == doctest::Approx(1.0 + period));
  CHECK(next_stream_deadline(1.0, 2.5, period) == doctest::Approx(2.5 + period));
}

TEST_CASE("live state with two cameras: one pose per robot, never flagged lost while another camera sees it") {
  LiveState live;
  for (int k = 0; k < 10; ++k) {
    bus::Poses a;  // camera 0 sees robot 1 at x = 1.000
    a.camera_id = 0;
    a.capture_time_s = 10.0 + 0.033 * k;
    a.robots = {{1, 1.000, 2.0, 0.0, 1.0, false}};
    bus::Poses b;  // camera 1 does not: its last known pose, lost
    b.camera_id = 1;
    b.capture_time_s = a.capture_time_s + 0.016;
    b.robots = {{1, 0.5, 0.5, 0.0, 0.0, true}};
    live.apply(a, a.capture_time_s);
    live.apply(b, b.capture_time_s);
  }
  const json j = json::parse(*live.snapshot(11.0).json);
  REQUIRE(j["robots"].size() == 1);
  CHECK(j["robots"][0]["pose"]["x_m"].get<double>() == doctest::Approx(1.0));
  CHECK_FALSE(j["robots"][0]["lost"].get<bool>());
  // Two cameras' circles of one obstacle: one.
  live.apply(bus::Obstacles{11.0, {{3.0, 1.0, 0.2}}, 0}, 11.0);
  live.apply(bus::Obstacles{11.0, {{3.02, 1.0, 0.2}}, 1}, 11.0);
  CHECK(json::parse(*live.snapshot(11.1).json)["obstacles"].size() == 1);
}

TEST_CASE("live state: a camera 1 h ahead does not move the robot's pose, and a disagreeing camera is counted") {
  LiveState live;
  // Cameras 0 and 1 (its PC clock 1 h ahead) see robot 1 at x 1.50; then camera 1 hangs and the robot drives to
  // x 1.00 in camera 0's frames. On raw stamps camera 1's last sighting stayed the newest: the page showed 1.50,
  // 0.5 m wrong.
  for (int k = 0; k < 40; ++k) {
    const double now = 10.0 + 0.033 * k;
    const double x = k < 10 ? 1.50 : std::max(1.00, 1.50 - 0.02 * (k - 9));  // 0.6 m/s
    live.apply(bus::Poses{static_cast<std::uint64_t>(k), now - 0.005, {{1, x, 2.0, 0.0, 1.0, false}}, 0}, now);
    if (k < 10)
      live.apply(bus::Poses{static_cast<std::uint64_t>(k), now + 3600.0, {{1, x, 2.0, 0.0, 1.0, false}}, 1}, now);
  }
  json j = json::parse(*live.snapshot(11.5).json);
  CHECK(j["robots"][0]["pose"]["x_m"].get<double>() == doctest::Approx(1.00));
  REQUIRE(j["cameras"].size() == 2);
  CHECK(j["cameras"][1]["clock_offset_s"].get<double>() == doctest::Approx(-3600.0));
  CHECK(j["cameras"][0]["disagreements"].get<int>() == 0);
  CHECK(j["cameras"][1]["disagreements"].get<int>() == 0);
  // Robot 2 seen 0.5 m apart by the two cameras: camera 1 (seen second) is refused and counted, not blended.
  live.apply(bus::Poses{40, 11.5, {{2, 3.0, 1.0, 0.0, 1.0, false}}, 0}, 11.505);
  live.apply(bus::Poses{40, 11.51 + 3600.0, {{2, 3.5, 1.0, 0.0, 1.0, false}}, 1}, 11.515);
  j = json::parse(*live.snapshot(11.6).json);
  CHECK(j["robots"][1]["pose"]["x_m"].get<double>() == doctest::Approx(3.0));
  CHECK(j["cameras"][0]["disagreements"].get<int>() == 0);
  CHECK(j["cameras"][1]["disagreements"].get<int>() == 1);
}

TEST_CASE("live state with a standby pair: each broker's stats apart, by its broker_id, not alternating") {
  LiveState live;
  const auto stats = [](std::string id, double uptime_s, std::uint32_t subscribers) {
    bus::BrokerStats b;
    b.stamp_s = uptime_s;
    b.uptime_s = uptime_s;
    b.subscribers = subscribers;
    b.publishers = 2;
    b.topics = {{"poses", 100, 1000, 30.0, 300.0}};
    b.broker_id = std::move(id);
    return b;
  };
  for (int k = 0; k < 3; ++k) {  // both once a second, interleaved
    live.apply(stats("pc1 tcp://0.0.0.0:5556", 100.0 + k, 5), 10.0 + k);
    live.apply(stats("pc2 tcp://0.0.0.0:5556", 7.0 + k, 4), 10.5 + k);
  }
  json j = json::parse(*live.snapshot(12.6).json);
  REQUIRE(j["brokers"].size() == 2);
  CHECK(j["brokers"][0]["id"] == "pc1 tcp://0.0.0.0:5556");
  CHECK(j["brokers"][0]["uptime_s"].get<double>() == 102.0);
  CHECK(j["brokers"][0]["subscribers"].get<int>() == 5);
  CHECK(j["brokers"][0]["age_s"].get<double>() == doctest::Approx(0.6));
  CHECK(j["brokers"][1]["id"] == "pc2 tcp://0.0.0.0:5556");
  CHECK(j["brokers"][1]["uptime_s"].get<double>() == 9.0);
  CHECK(j["brokers"][1]["subscribers"].get<int>() == 4);
  CHECK(j["brokers"][1]["messages_per_s"].get<double>() == 30.0);
  CHECK(j["broker"]["id"] == "pc2 tcp://0.0.0.0:5556");  // the one heard last, as the 2.1 field was
  // pc2 killed: its entry ages while pc1's stays fresh.
  for (int k = 3; k < 8; ++k) live.apply(stats("pc1 tcp://0.0.0.0:5556", 100.0 + k, 5), 10.0 + k);
  j = json::parse(*live.snapshot(17.2).json);
  REQUIRE(j["brokers"].size() == 2);
  CHECK(j["brokers"][0]["age_s"].get<double>() == doctest::Approx(0.2));
  CHECK(j["brokers"][1]["age_s"].get<double>() == doctest::Approx(4.7));
  CHECK(j["broker"]["id"] == "pc1 tcp://0.0.0.0:5556");
  // A 2.1 broker (no broker_id) is one more entry, named "".
  live.apply(stats("", 50.0, 1), 17.3);
  CHECK(json::parse(*live.snapshot(17.4).json)["brokers"].size() == 3);
}

// The dashboard in a real browser against the whole system on loopback: swarm-broker, swarm-sim world,
// a swarm-fw per robot on the sim board and swarm-dashboard (three robots, and the 100-robot
// scenario in two groups); browser_test.mjs drives Debian's chromium
// through playwright-core. While the browser acts, this test reads the bus itself and checks, at the
// moments the script marks, what the robots really did. Screenshots: <build>/tests/dashboard/*.png.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;
namespace fs = std::filesystem;

namespace {

const std::string kToken = "browser-test-token-7f3a9c";

struct TimedState {
  double at_s;
  bus::RobotState state;
};

// The whole system for one scenario: broker, world, a swarm-fw per robot id, the dashboard, and a bus
// observer of the robots' states and the commands; the mission sent with swarmctl, as an operator would.
struct Rig {
  std::string prefix = std::string(JETSWARM_BINARY_DIR) + "/node/dashboard";
  fs::path dir = fs::temp_directory_path() / ("jetswarm-dashboard-browser-" + std::to_string(::getpid()));
  struct Cleanup {
    fs::path d;
    ~Cleanup() { fs::remove_all(d); }
  } cleanup{dir};
  std::string scenario;
  std::unique_ptr<test::BrokerProcess> broker;
  std::unique_ptr<test::BrokerProcess> standby;  // a second broker following the first: the dashboard gets both
  std::unique_ptr<test::Process> world;
  std::map<int, std::unique_ptr<test::Process>> robots;
  std::unique_ptr<test::Process> dash;
  std::string frontend, backend, url;
  zmq::context_t ctx{1};
  std::unique_ptr<bus::Subscriber> observer;
  std::vector<TimedState> states;
  std::vector<bus::Message> commands;  // every command seen on the bus while the browser ran
  std::map<std::string, double> marks;
  std::string output;

  // `ids`: the robots that run swarm-fw; `n_robots`: the scenario's (the world writes their configs).
  // `with_standby`: a second broker (--peer the first) in the dashboard's endpoint lists (docs/DEPLOY.md 7), so the
  // page shows two brokers' stats.
  Rig(std::string scenario_file, const std::vector<int>& ids, int n_robots = 3, bool with_standby = false)
      : scenario(std::move(scenario_file)) {
    // playwright-core from npm, once per build dir (fails here, not in node, when npm is unreachable).
    REQUIRE(std::system(
                ("bash " + std::string(JETSWARM_SOURCE_DIR) + "/tests/dashboard/npm_install.sh " + prefix).c_str()) ==
            0);
    REQUIRE(fs::exists("/usr/bin/chromium"));
    fs::create_directories(dir);
    std::ofstream(dir / "token") << kToken << "\n";
    broker = std::make_unique<test::BrokerProcess>(
        SWARM_BROKER_PATH, std::vector<std::string>{"--state", (dir / "broker.state").string(), "--log-level", "warn"});
    REQUIRE_FALSE(broker->frontend.empty());
    REQUIRE_FALSE(broker->backend.empty());
    frontend = broker->frontend;
    backend = broker->backend;
    world = std::make_unique<test::Process>(std::vector<std::string>{SWARM_SIM_PATH, "world", scenario, "--frontend",
                                                                     frontend, "--backend", backend, "--robot-configs",
                                                                     (dir / "robots").string()});
    const auto config = [&](int id) { return dir / "robots" / ("robot_" + std::to_string(id) + ".toml"); };
    for (int i = 0; i < 200 && !fs::exists(config(n_robots)); ++i) std::this_thread::sleep_for(50ms);
    for (int id : ids)
      robots[id] = std::make_unique<test::Process>(
          std::vector<std::string>{SWARM_FW_PATH, "--config", config(id).string(), "--log-level", "warn", "run"});
    std::string dash_frontend = frontend, dash_backend = backend;
    if (with_standby) {
      standby = std::make_unique<test::BrokerProcess>(
          SWARM_BROKER_PATH, std::vector<std::string>{"--state", (dir / "standby.state").string(), "--peer", backend,
                                                      "--log-level", "warn"});
      REQUIRE_FALSE(standby->backend.empty());
      dash_frontend += "," + standby->frontend;
      dash_backend += "," + standby->backend;
    }
    dash = std::make_unique<test::Process>(std::vector<std::string>{
        SWARM_DASHBOARD_PATH, "--frontend", dash_frontend, "--backend", dash_backend, "--listen", "127.0.0.1:0",
        "--token-file", (dir / "token").string(), "--log-level", "warn"});
    const auto url_line = dash->read_line(10s);
    REQUIRE(url_line.has_value());
    REQUIRE(url_line->starts_with("url "));
    url = url_line->substr(4);
    MESSAGE("dashboard at " << url);
    observer = std::make_unique<bus::Subscriber>(ctx, backend);
    observer->subscribe(bus::kStatePrefix);
    observer->subscribe(bus::kCommandPrefix);
  }

  bool ctl(std::vector<std::string> args) {
    std::vector<std::string> argv = {SWARMCTL_PATH, "--frontend", frontend, "--backend", backend};
    argv.insert(argv.end(), args.begin(), args.end());
    return test::run_to_success(argv);
  }

  // Runs browser_test.mjs (with `extra` arguments), reading the bus and the script's marks together
  // until it exits (bounded: `bound_s`), calling `tick` between reads; its exit code.
  std::optional<int> run_browser(const std::vector<std::string>& extra, double bound_s,
                                 const std::function<void()>& tick = {}) {
    const fs::path shots = fs::path(JETSWARM_BINARY_DIR) / "tests" / "dashboard";
    fs::create_directories(shots);
    const double t_start = monotonic_s();
    std::vector<std::string> argv = {
        NODE_PATH, std::string(JETSWARM_SOURCE_DIR) + "/tests/dashboard/browser_test.mjs", url, kToken, shots.string(),
        prefix};
    argv.insert(argv.end(), extra.begin(), extra.end());
    test::Process browser(argv);
    std::optional<int> exit_code;
    while (monotonic_s() - t_start < bound_s) {
      for (int k = 0; k < 1000; ++k) {  // drain what is queued, waiting only for the first
        auto r = observer->receive(k == 0 ? 10ms : 0ms);
        if (!r) break;
        if (const auto* st = std::get_if<bus::RobotState>(&r->message))
          states.push_back({monotonic_s(), *st});
        else if (std::holds_alternative<bus::FormationCmd>(r->message) ||
                 std::holds_alternative<bus::GoalCmd>(r->message))
          commands.push_back(r->message);
      }
      while (auto line = browser.read_line(5ms)) {
        output += *line + "\n";
        if (line->starts_with("mark ")) marks[line->substr(5, line->find(' ', 5) - 5)] = monotonic_s();
      }
      if (tick) tick();
      if ((exit_code = browser.wait_exit(0ms))) break;
    }
    while (auto line = browser.read_line(100ms)) output += *line + "\n";
    MESSAGE("browser script (" << monotonic_s() - t_start << " s):\n" << output << browser.stderr_text());
    return exit_code;
  }

  // Every process still running: nothing crashed under the page (but the robots `killed`).
  void check_all_running(const std::set<int>& killed = {}) {
    CHECK_FALSE(dash->wait_exit(0ms).has_value());
    CHECK_FALSE(broker->proc.wait_exit(0ms).has_value());
    if (standby) CHECK_FALSE(standby->proc.wait_exit(0ms).has_value());
    CHECK_FALSE(world->wait_exit(0ms).has_value());
    for (auto& [id, r] : robots)
      if (killed.count(id) == 0U) CHECK_FALSE(r->wait_exit(0ms).has_value());
  }
};

}  // namespace

TEST_CASE(
    "in chromium: three robots move on the map, a Shift+click sets the goal, space e-stops, resume restarts, the "
    "header "
    "shows each of two brokers") {
  const std::string scenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/demo_swarm_obstacle.toml";
  Rig rig(scenario, {1, 2, 3}, 3, true);
  // The mission as an operator would start it from a terminal; the page takes over from there.
  REQUIRE(rig.ctl({"formation", "--scenario", scenario}));
  REQUIRE(rig.ctl({"goal", "--scenario", scenario}));
  REQUIRE(rig.ctl({"resume"}));

  const auto exit_code = rig.run_browser({}, 150.0);
  REQUIRE(exit_code.has_value());
  CHECK(*exit_code == 0);
  CHECK(rig.output.find("\nok\n") != std::string::npos);
  CHECK(fs::exists(fs::path(JETSWARM_BINARY_DIR) / "tests" / "dashboard" / "dashboard.png"));

  // What the bus says, independently of the page: every robot in estop within 2 s of the space bar,
  // and driving again within 3 s of the resume.
  auto& marks = rig.marks;
  REQUIRE(marks.count("estop") == 1);
  REQUIRE(marks.count("resume") == 1);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    std::optional<double> stopped_at;
    std::optional<double> moving_at;
    for (const auto& [at, s] : rig.states) {
      if (s.id != id) continue;
      if (!stopped_at && at > marks["estop"] && s.mode == bus::Mode::estop) stopped_at = at;
      if (!moving_at && at > marks["resume"] && s.mode != bus::Mode::estop && std::abs(s.v_mps) > 0.01) moving_at = at;
    }
    REQUIRE(stopped_at.has_value());
    CHECK(*stopped_at - marks["estop"] < 2.0);
    REQUIRE(moving_at.has_value());
    CHECK(*moving_at - marks["resume"] < 3.0);
  }
  rig.check_all_running();
}

TEST_CASE(
    "in chromium at 100 robots: the frame time, the table by group and fault, ids on the map, robot 57 found by "
    "search, a click selects, Shift+click and goal mode send goals, zoom and pan, redraw on resize, the e-stop ahead "
    "of queued snapshots, each group commanded") {
  // The 100-robot world (scale_100_crossing: two grids of 50); ten robots run swarm-fw (1-5, 51-54
  // and 57, the robot the page finds by its id: a hundred firmware processes saturate this 2-core machine today, load
  // average 25, and the page then got fewer than 100 snapshots in 30 s); the other 90 are poses only. The page makes
  // the groups (east 1-50, west 51-100) and gives each its goal; robot 3 is killed once its state shows it in east, so
  // the page must show a lost robot, sorted first.
  const std::string scenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/scale_100_crossing.toml";
  Rig rig(scenario, {1, 2, 3, 4, 5, 51, 52, 53, 54, 57}, 100);
  bool killed = false;
  const auto exit_code = rig.run_browser({"scale"}, 200.0, [&] {
    if (killed) return;
    for (const auto& [at, st] : rig.states)
      if (st.id == 3 && st.group == "east") {
        ::kill(rig.robots[3]->pid(), SIGKILL);
        killed = true;
        return;
      }
  });
  REQUIRE(exit_code.has_value());
  CHECK(*exit_code == 0);
  CHECK(killed);
  CHECK(rig.output.find("\nok\n") != std::string::npos);
  // The figures, for docs/PERFORMANCE.md (on stdout: doctest -s).
  const auto at = rig.output.find("DASHBOARD_FRAME|");
  REQUIRE(at != std::string::npos);
  std::cout << rig.output.substr(at, rig.output.find('\n', at) - at) << "\n";

  // The commands the page sent name the group it had selected, on the bus itself.
  const auto seq_of_mark = [&](const std::string& mark) -> std::uint64_t {
    const auto p = rig.output.find("mark " + mark + " ");
    return p == std::string::npos ? 0 : std::stoull(rig.output.substr(p + mark.size() + 6));
  };
  struct Expect {
    std::string mark, group;
    int leader;
  };
  for (const auto& e : {Expect{"formation-east", "east", 1}, Expect{"formation-west", "west", 51}}) {
    CAPTURE(e.mark);
    const auto seq = seq_of_mark(e.mark);
    REQUIRE(seq != 0);
    std::optional<bus::FormationCmd> seen;
    for (const auto& m : rig.commands)
      if (const auto* f = std::get_if<bus::FormationCmd>(&m); f && f->seq == seq) seen = *f;
    REQUIRE(seen.has_value());
    CHECK(seen->group == e.group);
    CHECK(seen->leader_id == e.leader);
    CHECK(seen->members.size() == 49);
  }
  for (const auto& [mark, group] : {std::pair{"goal-east", "east"}, std::pair{"goal-west", "west"}}) {
    CAPTURE(mark);
    const auto seq = seq_of_mark(mark);
    REQUIRE(seq != 0);
    std::optional<std::string> seen;
    for (const auto& m : rig.commands)
      if (const auto* g = std::get_if<bus::GoalCmd>(&m); g && g->seq == seq) seen = g->group;
    REQUIRE(seen.has_value());
    CHECK(*seen == group);
  }
  rig.check_all_running({3});
}

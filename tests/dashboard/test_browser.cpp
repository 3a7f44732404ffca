// The dashboard in a real browser against the whole system on loopback: swarm-broker, swarm-sim world,
// three swarm-fw on the sim board and swarm-dashboard; browser_test.mjs drives Debian's chromium
// through playwright-core. While the browser acts, this test reads the bus itself and checks, at the
// moments the script marks, what the robots really did. Screenshots: <build>/tests/dashboard/*.png.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;
namespace fs = std::filesystem;

namespace {

const std::string kScenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/demo_swarm_obstacle.toml";
const std::string kToken = "browser-test-token-7f3a9c";

struct TimedState {
  double at_s;
  bus::RobotState state;
};

}  // namespace

TEST_CASE("in chromium: three robots move on the map, a click sets the goal, space e-stops, resume restarts") {
  // playwright-core from npm, once per build dir (fails here, not in node, when npm is unreachable).
  const std::string prefix = std::string(JETSWARM_BINARY_DIR) + "/node/dashboard";
  REQUIRE(std::system(
              ("bash " + std::string(JETSWARM_SOURCE_DIR) + "/tests/dashboard/npm_install.sh " + prefix).c_str()) == 0);
  REQUIRE(fs::exists("/usr/bin/chromium"));

  const fs::path dir = fs::temp_directory_path() / ("jetswarm-dashboard-browser-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  struct Cleanup {
    fs::path d;
    ~Cleanup() { fs::remove_all(d); }
  } cleanup{dir};
  std::ofstream(dir / "token") << kToken << "\n";

  test::BrokerProcess broker(SWARM_BROKER_PATH, {"--state", (dir / "broker.state").string(), "--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  REQUIRE_FALSE(broker.backend.empty());
  const std::string frontend = broker.frontend;
  const std::string backend = broker.backend;
  test::Process world({SWARM_SIM_PATH, "world", kScenario, "--frontend", frontend, "--backend", backend,
                       "--robot-configs", (dir / "robots").string()});
  for (int i = 0; i < 100 && !fs::exists(dir / "robots" / "robot_3.toml"); ++i) std::this_thread::sleep_for(50ms);
  std::map<int, std::unique_ptr<test::Process>> robots;
  for (int id : {1, 2, 3})
    robots[id] = std::make_unique<test::Process>(std::vector<std::string>{
        SWARM_FW_PATH, "--config", (dir / "robots" / ("robot_" + std::to_string(id) + ".toml")).string(), "--log-level",
        "warn", "run"});
  test::Process dash({SWARM_DASHBOARD_PATH, "--frontend", frontend, "--backend", backend, "--listen", "127.0.0.1:0",
                      "--token-file", (dir / "token").string(), "--log-level", "warn"});
  const auto url_line = dash.read_line(10s);
  REQUIRE(url_line.has_value());
  REQUIRE(url_line->starts_with("url "));
  const std::string url = url_line->substr(4);
  MESSAGE("dashboard at " << url);

  zmq::context_t ctx(1);
  bus::Subscriber observer(ctx, backend);
  observer.subscribe(bus::kStatePrefix);

  auto ctl = [&](std::vector<std::string> args) {
    std::vector<std::string> argv = {SWARMCTL_PATH, "--frontend", frontend, "--backend", backend};
    argv.insert(argv.end(), args.begin(), args.end());
    test::Process p(argv);
    while (p.read_line(30s)) {
    }
    const auto code = p.wait_exit(30s);
    return code && *code == 0;
  };
  // The mission as an operator would start it from a terminal; the page takes over from there.
  REQUIRE(ctl({"formation", "--scenario", kScenario}));
  REQUIRE(ctl({"goal", "--scenario", kScenario}));
  REQUIRE(ctl({"resume"}));

  const fs::path shots = fs::path(JETSWARM_BINARY_DIR) / "tests" / "dashboard";
  fs::create_directories(shots);
  const double t_start = monotonic_s();
  test::Process browser({NODE_PATH, std::string(JETSWARM_SOURCE_DIR) + "/tests/dashboard/browser_test.mjs", url, kToken,
                         shots.string(), prefix});

  // Read the bus and the script's marks together until it exits (bounded: 150 s).
  std::vector<TimedState> states;
  std::map<std::string, double> marks;
  std::string output;
  std::optional<int> exit_code;
  while (monotonic_s() - t_start < 150.0) {
    for (int k = 0; k < 1000; ++k) {  // drain what is queued, waiting only for the first
      auto r = observer.receive(k == 0 ? 10ms : 0ms);
      if (!r) break;
      if (const auto* s = std::get_if<bus::RobotState>(&r->message)) states.push_back({monotonic_s(), *s});
    }
    while (auto line = browser.read_line(5ms)) {
      output += *line + "\n";
      if (line->starts_with("mark ")) marks[line->substr(5, line->find(' ', 5) - 5)] = monotonic_s();
    }
    if ((exit_code = browser.wait_exit(0ms))) break;
  }
  while (auto line = browser.read_line(100ms)) output += *line + "\n";
  MESSAGE("browser script (" << monotonic_s() - t_start << " s):\n" << output << browser.stderr_text());
  REQUIRE(exit_code.has_value());
  CHECK(*exit_code == 0);
  CHECK(output.find("\nok\n") != std::string::npos);
  CHECK(fs::exists(shots / "dashboard.png"));

  // What the bus says, independently of the page: every robot in estop within 2 s of the space bar,
  // and driving again within 3 s of the resume.
  REQUIRE(marks.count("estop") == 1);
  REQUIRE(marks.count("resume") == 1);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    std::optional<double> stopped_at;
    std::optional<double> moving_at;
    for (const auto& [at, s] : states) {
      if (s.id != id) continue;
      if (!stopped_at && at > marks["estop"] && s.mode == bus::Mode::estop) stopped_at = at;
      if (!moving_at && at > marks["resume"] && s.mode != bus::Mode::estop && std::abs(s.v_mps) > 0.01) moving_at = at;
    }
    REQUIRE(stopped_at.has_value());
    CHECK(*stopped_at - marks["estop"] < 2.0);
    REQUIRE(moving_at.has_value());
    CHECK(*moving_at - marks["resume"] < 3.0);
  }
  // Every process still running: nothing crashed under the page.
  CHECK_FALSE(dash.wait_exit(0ms).has_value());
  CHECK_FALSE(broker.proc.wait_exit(0ms).has_value());
  for (auto& [id, r] : robots) CHECK_FALSE(r->wait_exit(0ms).has_value());
}

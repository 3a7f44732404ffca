// The whole system across processes on loopback: swarm-broker, swarm-sim world, three swarm-fw on the
// sim board, swarmctl; faults injected by killing processes and degrading the camera. Every wait is
// bounded; timing bounds are generous (the figures themselves come from the benchmarks).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

#include "../broker/process.hpp"
#include "jetswarm/bus/client.hpp"
#include "jetswarm/sim/bus_report.hpp"
#include "jetswarm/sim/world.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;
namespace fs = std::filesystem;

namespace {

const std::string kScenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/demo_swarm_obstacle.toml";

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// The whole system; the test talks to it through the broker like any operator tool.
class System {
 public:
  explicit System(std::vector<std::string> world_extra = {})
      : dir_(fs::temp_directory_path() /
             ("jetswarm-system-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++))) {
    fs::create_directories(dir_);
    start_broker("tcp://127.0.0.1:*", "tcp://127.0.0.1:*");
    std::vector<std::string> world = {SWARM_SIM_PATH, "world",           kScenario,
                                      "--frontend",   frontend_,         "--backend",
                                      backend_,       "--robot-configs", (dir_ / "robots").string()};
    world.insert(world.end(), world_extra.begin(), world_extra.end());
    world_ = std::make_unique<test::Process>(world);
    for (int i = 0; i < 100 && !fs::exists(dir_ / "robots" / "robot_3.toml"); ++i) std::this_thread::sleep_for(50ms);
    for (int id : {1, 2, 3}) start_robot(id);
    observer_ = std::make_unique<bus::Subscriber>(ctx_, backend_);
    operator_ = std::make_unique<bus::Publisher>(ctx_, frontend_);  // connected early: no slow-joiner loss
    for (std::string_view t : {bus::kStatePrefix, bus::kWheelsPrefix, std::string_view(sim::kTruthTopic)})
      observer_->subscribe(t);
  }
  ~System() {
    robots_.clear();
    world_.reset();
    broker_.reset();
    fs::remove_all(dir_);
  }

  void start_broker(const std::string& fe, const std::string& be) {
    broker_ = std::make_unique<test::Process>(
        std::vector<std::string>{SWARM_BROKER_PATH, "--frontend", fe, "--backend", be, "--print-endpoints", "--state",
                                 (dir_ / "broker.state").string(), "--log-level", "warn"});
    for (int i = 0; i < 2; ++i) {
      const auto line = broker_->read_line(10s);
      REQUIRE(line.has_value());
      if (line->starts_with("frontend ")) frontend_ = line->substr(9);
      if (line->starts_with("backend ")) backend_ = line->substr(8);
    }
  }
  void kill_broker() {
    kill(broker_->pid(), SIGKILL);
    broker_->wait_exit(5s);
  }
  void restart_broker() { start_broker(frontend_, backend_); }  // the same ports, the persisted state

  void start_robot(int id) {
    robots_[id] = std::make_unique<test::Process>(std::vector<std::string>{
        SWARM_FW_PATH, "--config", (dir_ / "robots" / ("robot_" + std::to_string(id) + ".toml")).string(),
        "--log-level", "info", "run"});
  }
  void kill_robot(int id) {
    kill(robots_.at(id)->pid(), SIGKILL);
    robots_.at(id)->wait_exit(5s);
  }
  test::Process& robot(int id) { return *robots_.at(id); }
  void publish(const bus::Message& m) { operator_->publish(m); }

  // swarmctl as the operator runs it; true when every robot confirmed.
  bool ctl(std::vector<std::string> args, std::string* out = nullptr) {
    std::vector<std::string> argv = {SWARMCTL_PATH, "--frontend", frontend_, "--backend", backend_};
    argv.insert(argv.end(), args.begin(), args.end());
    test::Process p(argv);
    std::string text;
    while (auto line = p.read_line(30s)) text += *line + "\n";
    const auto code = p.wait_exit(30s);
    if (out != nullptr) *out = text + p.stderr_text();
    return code && *code == 0;
  }
  void start_mission() {
    REQUIRE(ctl({"formation", "--scenario", kScenario}));
    REQUIRE(ctl({"goal", "--scenario", kScenario}));
    REQUIRE(ctl({"resume"}));
  }

  // Reads the bus for `seconds`, keeping every record and the newest state and wheels per robot.
  void pump(double seconds) {
    const double until = now_s() + seconds;
    while (now_s() < until) {
      auto raw = observer_->receive_raw(10ms);
      if (!raw) continue;
      const std::string topic = raw->topic.to_string();
      const auto* data = static_cast<const std::uint8_t*>(raw->payload.data());
      records_.push_back({topic, 0, {data, data + raw->payload.size()}});
      const bus::Bytes bytes(data, raw->payload.size());
      if (topic.starts_with(bus::kStatePrefix)) {
        if (auto s = bus::decode<bus::RobotState>(bytes)) states_[s.value().id] = {s.value(), now_s()};
      } else if (topic.starts_with(bus::kWheelsPrefix)) {
        if (auto w = bus::decode<bus::Wheels>(bytes)) wheels_[w.value().id].push_back({w.value(), now_s()});
      }
    }
  }
  std::optional<bus::RobotState> state(int id) const {
    const auto it = states_.find(id);
    return it == states_.end() ? std::nullopt : std::optional(it->second.first);
  }
  // Wheel messages of robot id received after t.
  std::vector<bus::Wheels> wheels_after(int id, double t) const {
    std::vector<bus::Wheels> out;
    const auto it = wheels_.find(id);
    if (it == wheels_.end()) return out;
    for (const auto& [w, at] : it->second)
      if (at > t) out.push_back(w);
    return out;
  }
  std::optional<double> first_zero_wheels_after(int id, double t) const {
    const auto it = wheels_.find(id);
    if (it == wheels_.end()) return std::nullopt;
    for (const auto& [w, at] : it->second)
      if (at > t && w.left_mps == 0.0 && w.right_mps == 0.0) return at;
    return std::nullopt;
  }
  // The stamp (the robot's clock, this host's monotonic clock) of its first zero-wheels message stamped
  // after t: for waits the test spends blocked (swarmctl), when receive times say nothing.
  std::optional<double> first_zero_wheels_stamp_after(int id, double t) const {
    const auto it = wheels_.find(id);
    if (it == wheels_.end()) return std::nullopt;
    for (const auto& [w, at] : it->second)
      if (w.stamp_s > t && w.left_mps == 0.0 && w.right_mps == 0.0) return w.stamp_s;
    return std::nullopt;
  }
  const std::vector<sim::BusRecord>& records() const { return records_; }

 private:
  static inline int counter_ = 0;
  fs::path dir_;
  zmq::context_t ctx_{1};
  std::string frontend_;
  std::string backend_;
  std::unique_ptr<test::Process> broker_;
  std::unique_ptr<test::Process> world_;
  std::map<int, std::unique_ptr<test::Process>> robots_;
  std::unique_ptr<bus::Subscriber> observer_;
  std::unique_ptr<bus::Publisher> operator_;
  std::map<int, std::pair<bus::RobotState, double>> states_;
  std::map<int, std::vector<std::pair<bus::Wheels, double>>> wheels_;
  std::vector<sim::BusRecord> records_;
};

bool moving(const std::optional<bus::RobotState>& s) { return s && std::abs(s->v_mps) > 0.01; }

// The wall-clock time (seconds of the day) of the first log line of a process mentioning `text`.
std::optional<double> log_time_of(const std::string& log, const std::string& text) {
  for (std::size_t at = 0; (at = log.find(text, at)) != std::string::npos; ++at) {
    const std::size_t line = log.rfind('\n', at);
    const std::size_t start = line == std::string::npos ? 0 : line + 1;
    int h = 0;
    int m = 0;
    double s = 0.0;
    if (std::sscanf(log.c_str() + start, "%d:%d:%lf", &h, &m, &s) == 3) return h * 3600.0 + m * 60.0 + s;
  }
  return std::nullopt;
}

double wall_time_of_day() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t tt = std::chrono::system_clock::to_time_t(now);
  std::tm local{};
  localtime_r(&tt, &local);
  const double frac = std::chrono::duration<double>(now.time_since_epoch()).count() - static_cast<double>(tt);
  return local.tm_hour * 3600.0 + local.tm_min * 60.0 + local.tm_sec + frac;
}

}  // namespace

TEST_CASE("e-stop while moving: every wheel at zero within 200 ms, nothing moves until resume") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  for (int id : {1, 2, 3}) REQUIRE(moving(sys.state(id)));
  // Published once on a long-open connection (as the dashboard's button does), then confirmed by swarmctl.
  const double t_estop = now_s();
  sys.publish(bus::EstopCmd{static_cast<std::uint64_t>(std::time(nullptr)) * 1000, true});
  sys.pump(1.0);
  REQUIRE(sys.ctl({"estop"}));
  sys.pump(1.0);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    const auto zero = sys.first_zero_wheels_after(id, t_estop);
    REQUIRE(zero.has_value());
    CHECK(*zero - t_estop < 0.2);
    // Once zero, zero: nothing after the stop moves.
    bool after_zero = false;
    for (const auto& w : sys.wheels_after(id, *zero))
      after_zero = after_zero || w.left_mps != 0.0 || w.right_mps != 0.0;
    CHECK_FALSE(after_zero);
    CHECK(sys.state(id)->mode == bus::Mode::estop);
  }
  REQUIRE(sys.ctl({"resume"}));
  sys.pump(2.0);
  for (int id : {1, 2, 3}) CHECK(moving(sys.state(id)));

  // swarmctl estop as an operator types it: from the process start to every wheel at zero (wheel stamps).
  const double t_ctl = now_s();
  REQUIRE(sys.ctl({"estop"}));
  sys.pump(0.5);
  double worst = 0.0;
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    const auto zero = sys.first_zero_wheels_stamp_after(id, t_ctl);
    REQUIRE(zero.has_value());
    worst = std::max(worst, *zero - t_ctl);
  }
  MESSAGE("swarmctl estop: every wheel at zero " << worst * 1e3 << " ms after swarmctl started");
  CHECK(worst < 1.0);  // generous: a process start on a loaded machine; the figure goes to docs/SAFETY.md
  std::printf(
      "FAULT_ROW|e-stop from swarmctl (process start to the last wheel at zero, 3 robots)|the robots' "
      "e-stop (cmd/estop, latched)|%.3f s\n",
      worst);
}

TEST_CASE("kill a follower: the others go on, its dependant re-attaches, watch shows it lost, it rejoins") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  sys.kill_robot(2);  // robot 3 follows robots 1 and 2 (l-l)
  sys.pump(3.0);
  CHECK(moving(sys.state(1)));
  REQUIRE(sys.state(3).has_value());
  CHECK(sys.state(3)->mode == bus::Mode::formation_fallback);  // re-attached (l-psi) to robot 1
  CHECK(moving(sys.state(3)));
  std::string watch;
  sys.ctl({"watch", "--duration", "2"}, &watch);
  CHECK(watch.find("LOST") != std::string::npos);
  sys.start_robot(2);  // back: it gets formation and goal from the broker's latched state
  // ... but not the latched resume: a restarted robot waits, e-stopped, for an operator's new one.
  for (int i = 0; i < 20 && !(sys.state(2) && sys.state(2)->mode == bus::Mode::estop); ++i) sys.pump(0.5);
  REQUIRE(sys.state(2).has_value());
  CHECK(sys.state(2)->mode == bus::Mode::estop);
  REQUIRE(sys.ctl({"resume"}));
  auto both_in_formation = [&] {
    return sys.state(2) && sys.state(2)->mode == bus::Mode::formation && sys.state(3) &&
           sys.state(3)->mode == bus::Mode::formation;
  };
  for (int i = 0; i < 30 && !both_in_formation(); ++i) sys.pump(0.5);  // generous: a loaded machine
  INFO("robot 2 log:\n" << sys.robot(2).stderr_text());
  INFO("robot 3 log:\n" << sys.robot(3).stderr_text());
  REQUIRE(sys.state(2).has_value());
  CHECK(sys.state(2)->mode == bus::Mode::formation);
  CHECK(sys.state(3)->mode == bus::Mode::formation);
}

TEST_CASE("kill the broker: wheels stop within the stale limit, and restarted, robots resume and a new one joins") {
  System sys;
  sys.start_mission();
  sys.pump(4.0);
  for (int id : {1, 2, 3}) REQUIRE(moving(sys.state(id)));
  sys.kill_robot(3);  // robot 3 will start only after the broker's restart
  const double killed_at = wall_time_of_day();
  sys.kill_broker();
  double worst_stale = 0.0;
  std::this_thread::sleep_for(1500ms);
  for (int id : {1, 2}) {
    CAPTURE(id);
    // The firmware logs each mode change with its wall-clock time: it went stale within the limit.
    const auto stale_at = log_time_of(sys.robot(id).stderr_text(), "-> stale");
    REQUIRE(stale_at.has_value());
    CHECK(*stale_at - killed_at < 0.4 + 0.3);
    worst_stale = std::max(worst_stale, *stale_at - killed_at);
  }
  std::printf(
      "FAULT_ROW|broker killed (-9) while driving|each robot's stale stop (no pose for pose_timeout_s "
      "0.4 s)|%.3f s\n",
      worst_stale);
  sys.restart_broker();
  sys.start_robot(3);
  sys.pump(5.0);
  // Robots 1 and 2 kept their state across the blip and drive on; robot 3 started since: it waits.
  for (int id : {1, 2}) {
    CAPTURE(id);
    REQUIRE(sys.state(id).has_value());
    CHECK(sys.state(id)->mode != bus::Mode::stale);
    CHECK(moving(sys.state(id)));
  }
  REQUIRE(sys.state(3).has_value());
  CHECK(sys.state(3)->mode == bus::Mode::estop);
  REQUIRE(sys.ctl({"resume"}));
  sys.pump(3.0);
  CHECK(moving(sys.state(3)));
  CHECK(sys.state(3)->echoed.formation != 0);  // robot 3 got the formation from the persisted state
  CHECK(sys.state(3)->echoed.goal != 0);
}

TEST_CASE("30 % of the camera frames dropped and 100 ms of jitter: no collision, formation within 3 cm") {
  System sys({"--drop", "0.3", "--jitter", "0.1"});
  sys.start_mission();
  sys.pump(45.0);  // the leader reaches the goal in about 40 s at 0.12 m/s
  const sim::Scenario sc = sim::load_scenario(kScenario);
  const auto samples = sim::samples_from_bus(sc, sys.records());
  REQUIRE(samples.size() > 100);
  const sim::Metrics m = sim::compute_metrics(sc, samples);
  MESSAGE("formation max " << *m.formation_max_error_m << " m, rms " << *m.formation_rms_error_m << " m");
  CHECK(m.collisions == 0);
  CHECK(m.min_obstacle_clearance_m > 0.0);
  REQUIRE(m.formation_max_error_m.has_value());
  CHECK(*m.formation_max_error_m < 0.03);
}

#ifdef JETSWARM_WITH_RENDER
TEST_CASE("--render: frames drawn and detected by the vision pipeline close the loop to the wheels") {
  System sys({"--render"});
  sys.start_mission();
  sys.pump(12.0);
  for (int id : {1, 2, 3}) {
    CAPTURE(id);
    REQUIRE(sys.state(id).has_value());
    CHECK(sys.state(id)->mode != bus::Mode::stale);
    CHECK(moving(sys.state(id)));
    CHECK(sys.state(id)->pose_age_s < 0.4);
  }
  // The followers hold their places on poses that came through the camera model and the detector.
  sim::Scenario sc = sim::load_scenario(kScenario);
  sc.scoring.start_s = 6.0;  // a short run: score from when the formation has formed
  const sim::Metrics m = sim::compute_metrics(sc, sim::samples_from_bus(sc, sys.records()));
  CHECK(m.collisions == 0);
  REQUIRE(m.formation_rms_error_m.has_value());
  MESSAGE("formation rms through the rendered camera: " << *m.formation_rms_error_m << " m");
  CHECK(*m.formation_rms_error_m < 0.05);
}
#endif

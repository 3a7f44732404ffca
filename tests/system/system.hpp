// The whole system across processes on loopback for the system tests: swarm-broker, swarm-sim world,
// three swarm-fw on the sim board, swarmctl. Every wait is bounded. Times that a test must bound are
// taken from the processes' own stamps (wheel stamps, log times), never from how fast the test reads.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/sim/bus_report.hpp"
#include "jetswarm/sim/world.hpp"
#include "jetswarm/test/bus.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::test {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

inline const std::string kScenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/demo_swarm_obstacle.toml";

// The whole system; the test talks to it through the broker like any operator tool.
class System {
 public:
  /// `brokers` 2: a standby pair (docs/DEPLOY.md), every process given both in its endpoint lists.
  /// `vision_processes` (with --render in `world_extra`): one swarm-vision process per rendered camera, fed by
  /// the world's frame stream (--frames-bind) with the configs the world writes (--camera-configs).
  explicit System(std::vector<std::string> world_extra = {}, const std::string& scenario = kScenario,
                  const std::vector<int>& robot_ids = {1, 2, 3}, int brokers = 1, bool vision_processes = false)
      : dir_(fs::temp_directory_path() /
             ("jetswarm-system-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++))) {
    fs::create_directories(dir_);
    start_broker("tcp://127.0.0.1:*", "tcp://127.0.0.1:*");
    if (brokers == 2) {
      standby_ = std::make_unique<test::BrokerProcess>(
          SWARM_BROKER_PATH, std::vector<std::string>{"--state", (dir_ / "standby.state").string(), "--peer", backend_,
                                                      "--log-level", "warn"});
      REQUIRE_FALSE(standby_->backend.empty());
      // Each follows the other, as deployed (docs/DEPLOY.md 7): a command that reached only one broker (a
      // client's connection to the other not up yet when it sent) is taken by the other. The first broker,
      // started before the standby's ports were known, is restarted on its ports with --peer.
      const std::string fe = broker_->frontend;
      const std::string be = broker_->backend;
      broker_.reset();
      start_broker(fe, be);  // with --peer and both brokers in the endpoint lists
    }
    std::vector<std::string> world = {SWARM_SIM_PATH, "world",           scenario,
                                      "--frontend",   frontend_,         "--backend",
                                      backend_,       "--robot-configs", (dir_ / "robots").string()};
    world.insert(world.end(), world_extra.begin(), world_extra.end());
    if (vision_processes)
      world.insert(world.end(),
                   {"--frames-bind", "tcp://127.0.0.1:*", "--camera-configs", (dir_ / "cameras").string()});
    world_ = std::make_unique<test::Process>(world);
    const auto last = dir_ / "robots" / ("robot_" + std::to_string(robot_ids.back()) + ".toml");
    for (int i = 0; i < 100 && !fs::exists(last); ++i) std::this_thread::sleep_for(50ms);
    for (int id : robot_ids) start_robot(id);
    if (vision_processes) start_visions();
    observer_ = std::make_unique<bus::Subscriber>(ctx_, backend_);
    operator_ = std::make_unique<bus::Publisher>(ctx_, frontend_);  // connected early: no slow-joiner loss
    for (std::string_view t : {bus::kStatePrefix, bus::kWheelsPrefix, std::string_view(sim::kTruthTopic)})
      observer_->subscribe(t);
  }
  ~System() {
    robots_.clear();
    visions_.clear();
    world_.reset();
    broker_.reset();
    standby_.reset();
    fs::remove_all(dir_);
  }

  void start_broker(const std::string& fe, const std::string& be) {
    std::vector<std::string> args = {"--state", (dir_ / "broker.state").string(), "--log-level", "warn"};
    if (standby_) args.insert(args.end(), {"--peer", standby_->backend});
    broker_ = std::make_unique<test::BrokerProcess>(SWARM_BROKER_PATH, args, fe, be);
    REQUIRE_FALSE(broker_->frontend.empty());
    REQUIRE_FALSE(broker_->backend.empty());
    frontend_ = broker_->frontend;
    backend_ = broker_->backend;
    if (standby_) {
      frontend_ += "," + standby_->frontend;
      backend_ += "," + standby_->backend;
    }
  }
  void kill_broker() {
    kill(broker_->proc.pid(), SIGKILL);
    broker_->proc.wait_exit(5s);
  }
  void restart_broker() { start_broker(broker_->frontend, broker_->backend); }  // the same ports, the persisted state

  // The standby pair's second broker (System(..., 2)): killed -9, and restarted on its ports taking the first's
  // latched state (--peer) before it binds.
  void kill_standby() {
    kill(standby_->proc.pid(), SIGKILL);
    standby_->proc.wait_exit(5s);
  }
  void restart_standby() {
    const std::string fe = standby_->frontend;
    const std::string be = standby_->backend;
    standby_ = std::make_unique<test::BrokerProcess>(
        SWARM_BROKER_PATH,
        std::vector<std::string>{"--state", (dir_ / "standby.state").string(), "--peer", broker_->backend,
                                 "--log-level", "warn"},
        fe, be);
    REQUIRE_FALSE(standby_->backend.empty());
  }
  const std::string& broker_backend() const { return broker_->backend; }
  const std::string& standby_backend() const { return standby_->backend; }
  // Every state received (through every broker, each once), in arrival order.
  const std::vector<bus::RobotState>& all_states() const { return all_states_; }

  // The world prints `frames EP` once every camera's config is written: one swarm-vision per config then.
  void start_visions() {
#ifdef SWARM_VISION_PATH
    std::optional<std::string> line;
    for (int i = 0; i < 60 && !(line && line->starts_with("frames ")); ++i) line = world_->read_line(1s);
    REQUIRE_MESSAGE((line && line->starts_with("frames ")),
                    "the world printed no frames endpoint: " << world_->stderr_text());
    std::vector<fs::path> configs;
    for (const auto& e : fs::directory_iterator(dir_ / "cameras"))
      if (e.path().extension() == ".toml") configs.push_back(e.path());
    std::sort(configs.begin(), configs.end());
    REQUIRE_FALSE(configs.empty());
    for (const auto& c : configs)
      visions_.push_back(std::make_unique<test::Process>(
          std::vector<std::string>{SWARM_VISION_PATH, "--config", c.string(), "--log-level", "info"}));
#else
    FAIL("this build has no swarm-vision");
#endif
  }
  std::size_t vision_processes() const { return visions_.size(); }
  test::Process& vision(std::size_t i) { return *visions_.at(i); }
  test::Process& world() { return *world_; }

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
  bool ctl(std::vector<std::string> args, std::string* out = nullptr) { return finish_ctl(*start_ctl(args), out); }
  // swarmctl started and left running (several at once); finish_ctl waits for it.
  std::unique_ptr<test::Process> start_ctl(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {SWARMCTL_PATH, "--frontend", frontend_, "--backend", backend_};
    argv.insert(argv.end(), args.begin(), args.end());
    return std::make_unique<test::Process>(argv);
  }
  static bool finish_ctl(test::Process& p, std::string* out = nullptr) {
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
    const double until = monotonic_s() + seconds;
    while (monotonic_s() < until) {
      auto raw = observer_->receive_raw(10ms);
      if (!raw) continue;
      const std::string topic = raw->topic.to_string();
      const auto* data = static_cast<const std::uint8_t*>(raw->payload.data());
      records_.push_back({topic, 0, {data, data + raw->payload.size()}});
      const bus::Bytes bytes(data, raw->payload.size());
      if (topic.starts_with(bus::kStatePrefix)) {
        if (auto s = bus::decode<bus::RobotState>(bytes)) {
          states_[s.value().id] = {s.value(), monotonic_s()};
          all_states_.push_back(s.value());
        }
      } else if (topic.starts_with(bus::kWheelsPrefix)) {
        if (auto w = bus::decode<bus::Wheels>(bytes)) wheels_[w.value().id].push_back({w.value(), monotonic_s()});
      }
    }
  }
  std::optional<bus::RobotState> state(int id) const {
    const auto it = states_.find(id);
    return it == states_.end() ? std::nullopt : std::optional(it->second.first);
  }
  // Wheel messages of robot id stamped (by the robot) after t.
  std::vector<bus::Wheels> wheels_after(int id, double t) const {
    std::vector<bus::Wheels> out;
    const auto it = wheels_.find(id);
    if (it == wheels_.end()) return out;
    for (const auto& [w, at] : it->second)
      if (w.stamp_s > t) out.push_back(w);
    return out;
  }
  // Each robot's own stamp (its monotonic clock, the same clock as monotonic_s() on this host) of its first
  // zero wheel command stamped after t, by id, required of every robot: how fast each robot reacted, not how
  // fast the test read it.
  std::map<int, double> first_zero_wheels_after(double t) const {
    std::map<int, double> stamps;
    for (const auto& robot : robots_) {
      const int id = robot.first;
      std::optional<double> first;
      if (const auto it = wheels_.find(id); it != wheels_.end())
        for (const auto& [w, at] : it->second)
          if (!first && w.stamp_s > t && w.left_mps == 0.0 && w.right_mps == 0.0) first = w.stamp_s;
      REQUIRE_MESSAGE(first.has_value(), "robot " << id << " sent no zero wheels after " << t);
      stamps[id] = *first;
    }
    return stamps;
  }
  const std::vector<sim::BusRecord>& records() const { return records_; }
  /// Records `prefix` too from now on (pump keeps every record it reads).
  void observe(std::string_view prefix) { observer_->subscribe(prefix); }

 private:
  static inline int counter_ = 0;
  fs::path dir_;
  zmq::context_t ctx_{1};
  std::string frontend_;
  std::string backend_;
  std::unique_ptr<test::BrokerProcess> broker_;
  std::unique_ptr<test::BrokerProcess> standby_;
  std::vector<bus::RobotState> all_states_;
  std::unique_ptr<test::Process> world_;
  std::map<int, std::unique_ptr<test::Process>> robots_;
  std::vector<std::unique_ptr<test::Process>> visions_;  // one swarm-vision per rendered camera
  std::unique_ptr<bus::Subscriber> observer_;
  std::unique_ptr<bus::Publisher> operator_;
  std::map<int, std::pair<bus::RobotState, double>> states_;
  std::map<int, std::vector<std::pair<bus::Wheels, double>>> wheels_;
  std::vector<sim::BusRecord> records_;
};

inline bool moving(const std::optional<bus::RobotState>& s) { return s && std::abs(s->v_mps) > 0.01; }

// The wall-clock time (seconds of the day) of the first log line of a process mentioning `text`.
inline std::optional<double> log_time_of(const std::string& log, const std::string& text) {
  for (std::size_t at = 0; (at = log.find(text, at)) != std::string::npos; ++at) {
    const std::size_t line = log.rfind('\n', at);
    const std::size_t start = line == std::string::npos ? 0 : line + 1;
    int h = 0;
    int m = 0;
    double s = 0.0;
    // A line starts "YYYY-MM-DD HH:MM:SS.mmm" (shared/log/log.cpp); the day is today's.
    if (std::sscanf(log.c_str() + start, "%*d-%*d-%*d %d:%d:%lf", &h, &m, &s) == 3) return h * 3600.0 + m * 60.0 + s;
  }
  return std::nullopt;
}

inline double wall_time_of_day() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t tt = std::chrono::system_clock::to_time_t(now);
  std::tm local{};
  localtime_r(&tt, &local);
  const double frac = std::chrono::duration<double>(now.time_since_epoch()).count() - static_cast<double>(tt);
  return local.tm_hour * 3600.0 + local.tm_min * 60.0 + local.tm_sec + frac;
}

}  // namespace jetswarm::test

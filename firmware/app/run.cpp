#include "jetswarm/fw/run.hpp"

#include <spdlog/spdlog.h>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/bus/topics.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/fw/bench.hpp"
#include "jetswarm/fw/calibrate.hpp"
#include "jetswarm/fw/motor_hardware.hpp"
#include "jetswarm/fw/sd_notify.hpp"
#include "jetswarm/fw/static_endpoint.hpp"
#include "jetswarm/fw/stop_signal.hpp"

namespace jetswarm::fw {

namespace {

double monotonic_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The `sim` board: no hardware; the wheel speeds go on the bus (wheels/<id>/) for swarm-sim's world.
class SimBoard final : public drivers::WheelDrive {
 public:
  SimBoard(bus::Publisher& pub, int id, double max_mps, drivers::WheelCalibration left, drivers::WheelCalibration right)
      : pub_(pub), id_(id), max_mps_(max_mps), left_(left), right_(right) {}
  drivers::Result<> set_wheel_speeds(double left_mps, double right_mps) override {
    const auto s = drivers::sim_board_wheels(left_mps, right_mps, max_mps_, left_, right_);
    bus::Wheels w{static_cast<std::uint16_t>(id_), monotonic_s(), s.left_mps, s.right_mps, s.left_duty, s.right_duty};
    pub_.publish(w);  // at the high-water mark ZeroMQ drops it; the next cycle sends a newer one
    return {};
  }
  drivers::Result<> stop() override { return set_wheel_speeds(0.0, 0.0); }
  double max_wheel_speed_mps() const override { return max_mps_; }

 private:
  bus::Publisher& pub_;
  int id_;
  double max_mps_;
  drivers::WheelCalibration left_;
  drivers::WheelCalibration right_;
};

// Serialises every motor call between the loop and the watchdog, and stops on every way out.
class GuardedDrive {
 public:
  explicit GuardedDrive(drivers::WheelDrive& d) : drive_(d) {}
  ~GuardedDrive() { (void)stop(); }
  drivers::Result<> set(double l, double r) {
    std::lock_guard<std::mutex> lock(mutex_);
    return drive_.set_wheel_speeds(l, r);
  }
  drivers::Result<> stop() {
    std::lock_guard<std::mutex> lock(mutex_);
    return drive_.stop();
  }

 private:
  drivers::WheelDrive& drive_;
  std::mutex mutex_;
};

// Stops the wheels when the loop has not ticked for `limit_s` (a hung loop must not leave them running).
class Watchdog {
 public:
  Watchdog(GuardedDrive& drive, double limit_s) : drive_(drive), limit_s_(limit_s), thread_([this] { run(); }) {}
  ~Watchdog() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  void kick() { last_kick_s_.store(monotonic_s()); }
  std::uint64_t trips() const { return trips_.load(); }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mutex_);
    bool tripped = false;
    while (!done_) {
      cv_.wait_for(lock, std::chrono::milliseconds(20));
      const double silent = monotonic_s() - last_kick_s_.load();
      if (silent > limit_s_ && !tripped) {
        spdlog::error("watchdog: control loop silent for {:.0f} ms: motors stopped", silent * 1e3);
        (void)drive_.stop();
        tripped = true;
        ++trips_;
      } else if (silent <= limit_s_) {
        tripped = false;
      }
    }
  }
  GuardedDrive& drive_;
  double limit_s_;
  std::atomic<double> last_kick_s_{monotonic_s()};
  std::atomic<std::uint64_t> trips_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};

GuardedDrive* g_terminate_drive = nullptr;

// Percentiles of a bounded number of latency samples (the newest 100000 kept).
class LatencyStats {
 public:
  void add(double s) {
    if (samples_.size() < kMax) {
      samples_.push_back(s);
    } else {
      samples_[next_++ % kMax] = s;
    }
  }
  std::string summary() {
    if (samples_.empty()) return "none";
    std::vector<double> v = samples_;
    std::sort(v.begin(), v.end());
    auto pct = [&](double p) {
      return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
    };
    return fmt::format("n={} p50={:.3f} ms p99={:.3f} ms max={:.3f} ms", v.size(), pct(0.5) * 1e3, pct(0.99) * 1e3,
                       v.back() * 1e3);
  }

 private:
  static constexpr std::size_t kMax = 100000;
  std::vector<double> samples_;
  std::size_t next_ = 0;
};

std::optional<bus::CurveClientKeys> load_curve(const ConfigNode& b) {
  if (!b.has("curve_secret_key_file")) return std::nullopt;
  bus::CurveClientKeys keys;
  const auto secret = bus::read_key_file(b.string("curve_secret_key_file"));
  if (!secret) b.fail("curve_secret_key_file", secret.error());
  keys.secret_z85 = secret.value();
  const auto pub = bus::public_key_of(keys.secret_z85);
  if (!pub) b.fail("curve_secret_key_file", pub.error());
  keys.public_z85 = pub.value();
  const auto server = bus::read_key_file(b.string("curve_server_public_key_file"));
  if (!server) b.fail("curve_server_public_key_file", server.error());
  keys.server_public_z85 = server.value();
  return keys;
}

}  // namespace

RunConfig load_run_config(const std::string& path) {
  const ConfigNode root = ConfigNode::parse_file(path);
  root.allow_only({"robot", "bus", "control", "formation", "safety", "board"});
  RunConfig c;
  const ConfigNode r = root.table("robot");
  r.allow_only({"id", "clock", "calibration"});
  c.calibration_path = r.string("calibration", "");
  const auto id = r.integer("id");
  if (id < 0 || id > 65535) r.fail("id", "robot ids are 0..65535, got " + std::to_string(id));
  c.app.id = static_cast<int>(id);
  const std::string clock = r.string("clock", "shared");
  if (clock != "shared" && clock != "estimate")
    r.fail("clock", "must be \"shared\" (one host) or \"estimate\" (camera PC's clock estimated from the stream)");
  c.app.clock = clock == "estimate" ? ClockSync::Mode::estimate : ClockSync::Mode::shared;

  if (const auto b = root.find_table("bus")) {
    b->allow_only({"frontend", "backend", "wheels_endpoint", "curve_secret_key_file", "curve_server_public_key_file"});
    c.frontend = b->string("frontend", c.frontend);
    c.backend = b->string("backend", c.backend);
    c.wheels_endpoint = b->string("wheels_endpoint", "");
    c.curve = load_curve(*b);
  }
  auto& p = c.app.robot;
  if (const auto t = root.find_table("control")) {
    t->allow_only({"rate_hz", "state_min_rate_hz", "watchdog_s", "half_separation_m", "max_wheel_speed_mps",
                   "offset_d_m", "pose_timeout_s", "leader_timeout_s", "max_prediction_s", "k_l_per_s", "k_psi_per_s",
                   "ki_l_per_s2", "ki_psi_per_s2", "robot_radius_m", "delta_m"});
    c.control_rate_hz = t->positive("rate_hz", c.control_rate_hz);
    c.app.state_min_rate_hz = t->positive("state_min_rate_hz", c.app.state_min_rate_hz);
    if (c.app.state_min_rate_hz < 10.0) t->fail("state_min_rate_hz", "must be at least 10 (followers need it)");
    c.watchdog_s = t->positive("watchdog_s", c.watchdog_s);
    p.half_separation_m = t->positive("half_separation_m", p.half_separation_m);
    p.max_wheel_speed_mps = t->positive("max_wheel_speed_mps", p.max_wheel_speed_mps);
    p.offset_d_m = t->positive("offset_d_m", p.offset_d_m);
    p.pose_timeout_s = t->positive("pose_timeout_s", p.pose_timeout_s);
    p.leader_timeout_s = t->positive("leader_timeout_s", p.leader_timeout_s);
    p.max_prediction_s = t->non_negative("max_prediction_s", p.max_prediction_s);
    auto& g = c.app.gains;
    g.k_l_per_s = t->positive("k_l_per_s", g.k_l_per_s);
    g.k_psi_per_s = t->positive("k_psi_per_s", g.k_psi_per_s);
    g.ki_l_per_s2 = t->non_negative("ki_l_per_s2", g.ki_l_per_s2);
    g.ki_psi_per_s2 = t->non_negative("ki_psi_per_s2", g.ki_psi_per_s2);
    auto& a = c.app.leader.avoidance;
    a.robot_radius_m = t->positive("robot_radius_m", a.robot_radius_m);
    a.delta_m = t->non_negative("delta_m", a.delta_m);
  }
  if (const auto s = root.find_table("safety")) {
    s->allow_only({"enabled", "safety_distance_m", "body_radius_m", "barrier_gain"});
    p.safety.enabled = s->boolean("enabled", p.safety.enabled);
    p.safety.safety_distance_m = s->positive("safety_distance_m", p.safety.safety_distance_m);
    p.safety.body_radius_m = s->positive("body_radius_m", p.safety.body_radius_m);
    p.safety.barrier_gain = s->positive("barrier_gain", p.safety.barrier_gain);
  }
  if (const auto b = root.find_table("board")) c.board = load_board_config(*b);
  return c;
}

int run_robot(const RunConfig& cfg_in, const GlobalOptions& global, std::optional<double> max_duration_s) {
  RunConfig cfg = cfg_in;
  if (statically_linked()) {
    // The static (Jetson) build cannot use the system's NSS: names come from /etc/hosts only (docs/DEPLOY.md).
    for (std::string* ep : {&cfg.frontend, &cfg.backend, &cfg.wheels_endpoint}) {
      if (ep->empty()) continue;
      auto resolved = resolve_endpoint_host(*ep);
      if (!resolved) {
        spdlog::error("{}", resolved.error());
        return kExitUsage;
      }
      *ep = resolved.value();
    }
  }
  RobotAppConfig app_cfg = cfg.app;
  app_cfg.firmware_version = version_string();
  zmq::context_t context(1);
  bus::SocketOptions options;
  options.curve = cfg.curve;
  bus::Publisher pub(context, cfg.frontend, options);
  bus::Subscriber sub(context, cfg.backend, options);
  for (std::string_view t : {bus::kPosesTopic, bus::kObstaclesTopic, bus::kCommandPrefix, bus::kStatePrefix})
    sub.subscribe(t);

  // The wheels: the motor board over I2C, or the sim board on the bus.
  std::unique_ptr<MotorHardware> hardware;
  std::unique_ptr<bus::Publisher> wheels_pub;
  std::unique_ptr<SimBoard> sim_board;
  drivers::WheelDrive* drive = nullptr;
  if (cfg.board.kind == BoardKind::sim) {
    wheels_pub = std::make_unique<bus::Publisher>(
        context, cfg.wheels_endpoint.empty() ? cfg.frontend : cfg.wheels_endpoint, options);
    sim_board = std::make_unique<SimBoard>(*wheels_pub, cfg.app.id, app_cfg.robot.max_wheel_speed_mps, cfg.board.left,
                                           cfg.board.right);
    drive = sim_board.get();
  } else {
    auto opened = MotorHardware::open(cfg.board, hardware_options(global));
    if (!opened) {
      spdlog::error("{}", opened.error().message);
      return kExitFailed;
    }
    hardware = std::move(opened.value());
    drive = &hardware->drive();
    app_cfg.robot.max_wheel_speed_mps = std::min(app_cfg.robot.max_wheel_speed_mps, drive->max_wheel_speed_mps());
  }
  GuardedDrive guarded(*drive);
  g_terminate_drive = &guarded;
  const auto previous_terminate = std::set_terminate([] {
    if (g_terminate_drive != nullptr) (void)g_terminate_drive->stop();
    std::abort();
  });
  (void)guarded.stop();

  RobotApp app(app_cfg);
  Watchdog watchdog(guarded, cfg.watchdog_s);
  spdlog::info("robot {} on {} board: subscribing at {}, publishing at {}; e-stop engaged until resumed", cfg.app.id,
               board_kind_name(cfg.board.kind), cfg.backend, cfg.frontend);
  (void)sd_notify("READY=1");

  const double period = 1.0 / cfg.control_rate_hz;
  const double start = monotonic_s();
  double next = start;
  double last_step = start;
  int exit_code = kExitOk;
  int i2c_failures = 0;
  bus::Mode last_mode = bus::Mode::idle;
  LatencyStats latency_pose;
  LatencyStats latency_tick;
  while (!stop_requested()) {
    const double now0 = monotonic_s();
    if (max_duration_s && now0 - start > *max_duration_s) break;
    // Wait for messages until the next tick; a new pose wakes the loop at once.
    const auto wait = std::chrono::milliseconds(static_cast<long>(std::max(0.0, (next - now0) * 1e3)));
    bus::Latest latest;
    try {
      latest = sub.poll_latest(wait);
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;  // the motors stop on the way out (GuardedDrive)
      continue;                     // a signal: the loop condition sees the stop request
    }
    const double now = monotonic_s();
    bool new_pose = false;
    for (const auto& [topic, message] : latest) {
      app.on_message(message, now);
      new_pose = new_pose || std::holds_alternative<bus::Poses>(message);
    }
    if (now < next && !new_pose) continue;

    RobotApp::Step step = app.step(now);
    if (step.state.mode != last_mode) {  // every transition in the log, for operators and the fault tests
      spdlog::info("mode {} -> {}", bus::to_string(last_mode), bus::to_string(step.state.mode));
      last_mode = step.state.mode;
    }
    const auto& w = step.output.wheels;
    const bool finite = std::isfinite(w.left_mps) && std::isfinite(w.right_mps);
    const auto result = finite ? guarded.set(w.left_mps, w.right_mps) : guarded.stop();
    // End-to-end latency, capture -> wheel command written, on the shared clock (docs/PERFORMANCE.md):
    // steps woken by a new pose apart from those that waited for the loop's tick.
    if (const auto capture = app.own_capture_time_s(); capture && step.output.mode != control::Mode::Stale)
      (new_pose ? latency_pose : latency_tick).add(monotonic_s() - *capture);
    if (!result) {
      ++i2c_failures;
      app.set_error(result.error().message);
      spdlog::error("{}", result.error().message);
      (void)guarded.stop();
      if (i2c_failures >= 3) {  // each call already retried; three failed cycles in a row: give up, stopped
        exit_code = kExitFailed;
        break;
      }
    } else {
      i2c_failures = 0;
    }
    watchdog.kick();
    (void)sd_notify("WATCHDOG=1");
    if (step.publish_state) pub.publish(step.state);

    const double cycle = now - last_step;
    last_step = now;
    const bool overrun = monotonic_s() - now > period;
    app.record_cycle(cycle, overrun);
    if (now >= next) next = std::max(next + period, now);  // never try to catch up a backlog of ticks
  }
  (void)sd_notify("STOPPING=1");
  (void)guarded.stop();
  // Tell the others we are gone: a final state with the wheels at zero.
  RobotApp::Step last = app.step(monotonic_s());
  last.state.mode = bus::Mode::idle;
  last.state.v_mps = last.state.w_radps = last.state.left_mps = last.state.right_mps = 0.0;
  pub.publish(last.state);
  std::set_terminate(previous_terminate);
  g_terminate_drive = nullptr;
  spdlog::info("latency capture->wheels, steps on a new pose: {}; on the loop's tick: {}", latency_pose.summary(),
               latency_tick.summary());
  spdlog::info("robot {} stopped (motors off)", cfg.app.id);
  return stop_requested() && exit_code == kExitOk ? kExitOk : exit_code;
}

void add_run_command(CLI::App& app, CliContext& ctx) {
  auto* run = app.add_subcommand("run",
                                 "the control loop: poses from the broker, leader or follower control, the wheels, "
                                 "state published (needs --config with a [robot] id)");
  static std::optional<double> duration;
  run->add_option("--duration", duration, "stop after this many seconds (tests)")->check(CLI::PositiveNumber);
  run->callback([&ctx] {
    ctx.action = [&ctx] {
      if (ctx.global.config_path.empty()) {
        std::fprintf(stderr, "swarm-fw run: --config FILE is required (see firmware/app/robot.example.toml)\n");
        return kExitUsage;
      }
      RunConfig cfg = load_run_config(ctx.global.config_path);
      cfg.board = resolve_board_config(ctx.global);
      // The wheel calibration (swarm-fw calibrate): named in the config, or the robot's default file. A sim
      // robot uses only one its config names, so a real robot's file on a development PC never reaches it.
      if (const auto cal = load_run_calibration(cfg.calibration_path, cfg.board.kind == BoardKind::sim
                                                                          ? std::string()
                                                                          : calibration::kDefaultCalibrationPath)) {
        apply_calibration(*cal, cfg);
        spdlog::info("wheel calibration applied");
      }
      return run_robot(cfg, ctx.global, duration);
    };
  });
}

}  // namespace jetswarm::fw

#include "jetswarm/fw/run.hpp"

#include "jetswarm/control/safety.hpp"

#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <functional>
#include <mutex>
#include <new>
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
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::fw {

namespace {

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

}  // namespace

namespace {

// The static (Jetson) build cannot use the system's NSS: names come from /etc/hosts only (docs/DEPLOY.md).
bool resolve_endpoints(RunConfig& cfg) {
  if (!statically_linked()) return true;
  for (std::string* ep : {&cfg.frontend, &cfg.backend, &cfg.wheels_endpoint}) {
    if (ep->empty()) continue;
    auto resolved = resolve_endpoint_host(*ep);
    if (!resolved) {
      spdlog::error("{}", resolved.error());
      return false;
    }
    *ep = resolved.value();
  }
  return true;
}

}  // namespace

int run_robot(const RunConfig& cfg_in, const GlobalOptions& global, std::optional<double> max_duration_s,
              const std::function<void()>& on_tick) {
  RunConfig cfg = cfg_in;
  if (!resolve_endpoints(cfg)) return kExitBadInput;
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
      app.set_error("i2c", result.error().message);
      spdlog::error("{}", result.error().message);
      (void)guarded.stop();
      if (i2c_failures >= 3) {  // each call already retried; three failed cycles in a row: give up, stopped
        exit_code = kExitFailed;
        break;
      }
    } else {
      if (i2c_failures > 0) app.clear_error("i2c");
      i2c_failures = 0;
    }
    watchdog.kick();
    if (on_tick) on_tick();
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

namespace {

// The child's heartbeat, in memory shared with the supervisor: monotonic nanoseconds of its last tick.
struct Heartbeat {
  std::atomic<std::int64_t> last_ns{0};
};
static_assert(std::atomic<std::int64_t>::is_always_lock_free, "the heartbeat is shared between processes");

// What the supervisor writes when the loop stalls or dies: the motor board (ALL_LED full off, no chip
// init) or, for the sim board, zero wheels on the bus. Opened before the child starts driving.
class StopPath {
 public:
  static std::unique_ptr<StopPath> open(const RunConfig& cfg, const GlobalOptions& global) {
    auto p = std::unique_ptr<StopPath>(new StopPath());
    if (cfg.board.kind == BoardKind::sim) {
      bus::SocketOptions options;
      options.curve = cfg.curve;
      p->context_ = std::make_unique<zmq::context_t>(1);
      p->pub_ = std::make_unique<bus::Publisher>(
          *p->context_, cfg.wheels_endpoint.empty() ? cfg.frontend : cfg.wheels_endpoint, options);
      p->sim_ = std::make_unique<SimBoard>(*p->pub_, cfg.app.id, cfg.app.robot.max_wheel_speed_mps, cfg.board.left,
                                           cfg.board.right);
      return p;
    }
    auto options = hardware_options(global);
    options.init = false;
    auto hw = MotorHardware::open(cfg.board, options);
    if (!hw) {
      spdlog::error("supervisor: {}", hw.error().message);
      return nullptr;
    }
    p->hardware_ = std::move(hw.value());
    return p;
  }
  drivers::Result<> stop() { return sim_ ? sim_->stop() : hardware_->stop(); }

 private:
  StopPath() = default;
  std::unique_ptr<zmq::context_t> context_;
  std::unique_ptr<bus::Publisher> pub_;
  std::unique_ptr<SimBoard> sim_;
  std::unique_ptr<MotorHardware> hardware_;
};

int exit_status(int wait_status) {
  return WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : 128 + WTERMSIG(wait_status);
}

}  // namespace

int supervise_robot(const RunConfig& cfg_in, const GlobalOptions& global, std::optional<double> max_duration_s) {
  RunConfig cfg = cfg_in;
  if (!resolve_endpoints(cfg)) return kExitBadInput;
  void* shared = ::mmap(nullptr, sizeof(Heartbeat), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (shared == MAP_FAILED) {
    spdlog::error("supervisor: mmap: {}", std::strerror(errno));
    return kExitFailed;
  }
  auto* heartbeat = new (shared) Heartbeat();
  const pid_t parent = ::getpid();
  std::fflush(nullptr);
  const pid_t child = ::fork();
  if (child < 0) {
    spdlog::error("supervisor: fork: {}", std::strerror(errno));
    return kExitFailed;
  }
  if (child == 0) {
    // The control loop. If the supervisor dies, SIGTERM: the loop stops the motors itself and exits.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) request_stop();
    // systemd hears from the supervisor only (NotifyAccess=main): it pings while this loop ticks.
    ::unsetenv("NOTIFY_SOCKET");
    ::unsetenv("WATCHDOG_USEC");
    ::unsetenv("WATCHDOG_PID");
    const int code = run_robot(cfg, global, max_duration_s,
                               [heartbeat] { heartbeat->last_ns.store(monotonic_ns(), std::memory_order_relaxed); });
    spdlog::default_logger()->flush();
    std::fflush(nullptr);
    ::_exit(code);
  }

  spdlog::info("supervisor: control loop is pid {}; motors stopped if it is silent for {:.0f} ms or exits", child,
               cfg.watchdog_s * 1e3);
  auto stop_path = StopPath::open(cfg, global);
  if (!stop_path) {  // no way to stop the motors from here: do not let the loop drive them
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
    return kExitFailed;
  }
  auto stop_motors = [&](const char* why) {
    const auto r = stop_path->stop();
    if (r.ok()) {
      spdlog::warn("supervisor: {}: motors stopped", why);
    } else {
      spdlog::error("supervisor: {}: stopping the motors failed: {}", why, r.error().message);
    }
  };
  const auto limit_ns = static_cast<std::int64_t>(cfg.watchdog_s * 1e9);
  bool ready = false;
  std::int64_t last_notify_ns = 0;
  std::optional<std::int64_t> term_sent_ns;
  for (;;) {
    int status = 0;
    const pid_t r = ::waitpid(child, &status, WNOHANG);
    if (r == child) {
      const int code = exit_status(status);
      if (code != kExitOk)
        stop_motors(fmt::format("control loop exited with status {}", code).c_str());
      else
        (void)stop_path->stop();  // it stopped them itself; once more costs nothing
      (void)sd_notify("STOPPING=1");
      return code;
    }
    const std::int64_t now = monotonic_ns();
    if (stop_requested() && !term_sent_ns) {  // SIGTERM/SIGINT: the loop stops the motors and exits
      ::kill(child, SIGTERM);
      term_sent_ns = now;
    }
    const std::int64_t last = heartbeat->last_ns.load(std::memory_order_relaxed);
    const bool silent = last != 0 && now - last > limit_ns;
    const bool term_overdue = term_sent_ns && now - *term_sent_ns > 3'000'000'000;
    if (silent || term_overdue) {
      // Hung (SIGSTOP, a stuck thread, a loop that ended without exiting): kill it so it can never write
      // again, then stop the motors. Written again once it is gone, in case it wrote in between.
      ::kill(child, SIGKILL);
      const std::string why = silent ? fmt::format("control loop silent for {:.0f} ms (limit {:.0f} ms): killed",
                                                   static_cast<double>(now - last) / 1e6, cfg.watchdog_s * 1e3)
                                     : std::string("control loop did not exit 3 s after SIGTERM: killed");
      stop_motors(why.c_str());
      ::waitpid(child, nullptr, 0);
      (void)stop_path->stop();
      (void)sd_notify("STOPPING=1");
      return kExitFailed;
    }
    if (last != 0 && !ready) {
      (void)sd_notify("READY=1");
      ready = true;
    }
    if (ready && now - last_notify_ns > 50'000'000) {  // the loop is alive: tell systemd's watchdog
      (void)sd_notify("WATCHDOG=1");
      last_notify_ns = now;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

void add_config_reference_command(CLI::App& app, CliContext& ctx) {
  auto* ref = app.add_subcommand("config-reference",
                                 "print every key of a robot config's [control], [leader] and [safety] tables, with "
                                 "unit, default and accepted values (the text of docs/CONFIG.md)");
  ref->callback([&ctx] {
    ctx.action = [] {
      std::fputs(config_reference_markdown().c_str(), stdout);
      return std::fflush(stdout) == 0 ? kExitOk : kExitFailed;
    };
  });
}

void add_run_command(CLI::App& app, CliContext& ctx) {
  auto* run = app.add_subcommand("run",
                                 "the control loop: poses from the broker, leader or follower control, the wheels, "
                                 "state published (needs --config with a [robot] id)");
  static std::optional<double> duration;
  static bool supervise = false;
  run->add_option("--duration", duration, "stop after this many seconds (tests)")
      ->check(finite_number())
      ->check(CLI::PositiveNumber);
  run->add_flag("--supervise", supervise,
                "run the loop in a child process and stop the motors from this one when the loop is silent for "
                "[control] watchdog_s or exits (a hung or killed loop cannot stop them itself)");
  run->callback([&ctx] {
    ctx.action = [&ctx] {
      if (ctx.global.config_path.empty()) {
        std::fprintf(stderr, "swarm-fw run: --config FILE is required (see firmware/app/robot.example.toml)\n");
        return kExitBadInput;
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
      return supervise ? supervise_robot(cfg, ctx.global, duration) : run_robot(cfg, ctx.global, duration);
    };
  });
}

}  // namespace jetswarm::fw

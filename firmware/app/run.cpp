#include "jetswarm/fw/run.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "jetswarm/bus/topics.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/fw/calibrate.hpp"
#include "jetswarm/fw/latency_stats.hpp"
#include "jetswarm/fw/mode_log.hpp"
#include "jetswarm/fw/robot_wheels.hpp"
#include "jetswarm/fw/sd_notify.hpp"
#include "jetswarm/fw/state_interest.hpp"
#include "jetswarm/fw/static_endpoint.hpp"
#include "jetswarm/fw/step_schedule.hpp"
#include "jetswarm/fw/supervise.hpp"
#include "jetswarm/fw/watchdog.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::fw {

namespace {

/// The state subscriptions StateInterest asks for, applied to the robot's state socket.
class StateSubscriptions {
 public:
  explicit StateSubscriptions(bus::Subscriber& sub) : sub_(sub) { sub_.subscribe(bus::kStatePrefix); }

  void update(const std::vector<int>& used, std::size_t robots_in_poses, double now_s) {
    const auto& change = interest_.update(used, robots_in_poses, now_s);
    for (int id : change.subscribe) sub_.subscribe(bus::state_topic(static_cast<std::uint16_t>(id)));
    if (change.all_on) sub_.subscribe(bus::kStatePrefix);
    if (change.all_off) sub_.unsubscribe(bus::kStatePrefix);
    for (int id : change.unsubscribe) sub_.unsubscribe(bus::state_topic(static_cast<std::uint16_t>(id)));
  }

 private:
  bus::Subscriber& sub_;
  StateInterest interest_;  // every robot's until the first poses
};

/// This poll's cmd/velocity steps, newest first until one reads: only this robot's entry of it is read (in
/// place); a refused step is counted as the subscriber counts its own refusals, and the one before it tried.
void take_velocity(RobotApp& app, bus::Subscriber& sub, const std::vector<zmq::message_t>& raw, double now_s) {
  for (auto it = raw.rbegin(); it != raw.rend(); ++it) {
    const auto step = bus::find_velocity({static_cast<const std::uint8_t*>(it->data()), it->size()},
                                         static_cast<std::uint16_t>(app.id()));
    if (step) {
      app.on_velocity(step.value(), now_s);
      return;
    }
    sub.record_rejection(bus::kVelocityTopic, step.error());
  }
}

}  // namespace

int run_robot(const RunConfig& cfg_in, const GlobalOptions& global, std::optional<double> max_duration_s,
              const std::function<void()>& on_tick) {
  RunConfig cfg = cfg_in;
  if (!resolve_static_endpoints(cfg)) return kExitBadInput;
  RobotAppConfig app_cfg = cfg.app;
  app_cfg.firmware_version = version_string();
  zmq::context_t context(1);
  bus::SocketOptions options;
  options.curve = cfg.curve;
  bus::Publisher pub(context, cfg.frontend, options);
  // Two sockets: the loop waits on poses and commands only, and takes the other robots' states (about
  // 100 times as many messages at 100 robots) from their own socket when it steps. Woken by every state,
  // the loop spent most of its CPU in ZeroMQ's poll and wake-ups (docs/PERFORMANCE.md, "100 robots").
  bus::Subscriber sub(context, cfg.backend, options);
  for (std::string_view t : {bus::kPosesTopic, bus::kObstaclesTopic, bus::kCommandPrefix}) sub.subscribe(t);
  // Named in the broker's per-subscriber statistics (stats/broker): nothing is published under it.
  const std::string peer_name = bus::robot_peer_name(static_cast<std::uint16_t>(cfg.app.id));
  sub.subscribe(peer_name);
  sub.watch_connections();  // a broker back: stopped until its e-stop word (RobotApp::on_bus_connected)
  // And of the states only those of the robots it uses (RobotApp::state_ids_used: its formation and the
  // robots near enough to constrain it): every robot's at 100 robots made the broker send each state to
  // every robot (N squared). Until the first poses, and whenever it reads every entry, all of them.
  bus::Subscriber states(context, cfg.backend, options);
  states.subscribe(peer_name);
  StateSubscriptions subscribed(states);

  auto wheels = RobotWheels::open(cfg, hardware_options(global), context);
  if (!wheels) {
    spdlog::error("{}", wheels.error().message);
    return kExitFailed;
  }
  app_cfg.control.robot.max_wheel_speed_mps =
      std::min(app_cfg.control.robot.max_wheel_speed_mps, wheels.value()->max_wheel_speed_mps());
  // What the drive sends as exact zero: control publishes what the wheels then perform (and turns above it).
  app_cfg.control.robot.wheel_stop_below_mps = std::max(cfg.board.left.stop_below_mps, cfg.board.right.stop_below_mps);
  GuardedDrive guarded(*wheels.value());
  const StopOnTerminate stop_on_terminate(guarded);
  (void)guarded.stop();

  RobotApp app(app_cfg);
  Watchdog watchdog(guarded, cfg.app.control.watchdog_s);
  spdlog::info("robot {} on {} board: subscribing at {}, publishing at {}; e-stop engaged until resumed", cfg.app.id,
               board_kind_name(cfg.board.kind), cfg.backend, cfg.frontend);
  (void)sd_notify("READY=1");

  const double period = 1.0 / cfg.app.control.rate_hz;
  const double start = monotonic_s();
  StepSchedule schedule(period, start);
  double last_step = start;
  int exit_code = kExitOk;
  int i2c_failures = 0;
  bus::Mode last_mode = bus::Mode::idle;
  ModeLog mode_log;
  LatencyStats latency_pose;
  LatencyStats latency_tick;
  std::uint64_t wakeups = 0;  // the loop's turns (each a poll), against its steps: no busy waiting
  std::uint64_t steps = 0;
  std::vector<zmq::message_t> raw_poses;     // this poll's poses payloads, oldest first
  std::vector<zmq::message_t> raw_velocity;  // ... and cmd/velocity steps (its own entry read in place)
  const bus::Subscriber::RawFeed raw_feeds[] = {{bus::kPosesTopic, &raw_poses}, {bus::kVelocityTopic, &raw_velocity}};
  bus::PosesView poses;
  while (!stop_requested()) {
    const double now0 = monotonic_s();
    if (max_duration_s && now0 - start > *max_duration_s) break;
    // Wait for messages until the next tick; a new pose wakes the loop at once. Rounded up: rounded down,
    // the last millisecond before each tick was a busy loop of zero-timeout polls (up to 5 % of a core).
    const auto wait =
        std::chrono::milliseconds(static_cast<long>(std::ceil(std::max(0.0, (schedule.next_s() - now0) * 1e3))));
    ++wakeups;
    bus::Latest latest;
    raw_poses.clear();
    raw_velocity.clear();
    try {
      latest = sub.poll_latest(wait, raw_feeds);
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;  // the motors stop on the way out (GuardedDrive)
      continue;                     // a signal: the loop condition sees the stop request
    }
    const double now = monotonic_s();
    bool new_pose = false;
    if (latest.after_connection) app.on_bus_connected();
    for (const auto& e : latest) app.on_message(e.message, now);
    take_velocity(app, sub, raw_velocity, now);
    // Poses are read in place, only the entries this robot uses: the newest that is valid (a refused one
    // is counted, and the one before it is tried, as poll_latest keeps the newest valid of a topic).
    for (auto it = raw_poses.rbegin(); it != raw_poses.rend() && !new_pose; ++it) {
      auto read = poses.assign({static_cast<const std::uint8_t*>(it->data()), it->size()});
      if (read) read = app.on_poses(poses, now);
      if (read) {
        new_pose = true;
        subscribed.update(app.state_ids_used(), poses.size(), now);
      } else
        sub.record_rejection(bus::kPosesTopic, read.error());
    }
    if (!schedule.due(now, new_pose)) continue;
    // The states that came since the last step, the newest of each robot, taken in as if they arrived now
    // (at most a tick after they did: their freshness is judged on arrival, against leader_timeout_s).
    bus::Latest others;
    try {
      others = states.poll_latest(std::chrono::milliseconds(0));
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;  // a signal: the next step takes them
    }
    for (const auto& e : others) app.on_message(e.message, now);

    RobotApp::Step step = app.step(now);
    ++steps;
    if (step.state.mode != last_mode) {  // in the log for operators, repeats of a kind at most every 10 s
      if (const auto line = mode_log.transition(last_mode, step.state.mode, now)) spdlog::info("{}", *line);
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
    schedule.stepped(now, new_pose);  // the tick fills the gaps between poses
  }
  (void)sd_notify("STOPPING=1");
  (void)guarded.stop();
  // Tell the others we are gone: a final state with the wheels at zero.
  RobotApp::Step last = app.step(monotonic_s());
  last.state.mode = bus::Mode::idle;
  last.state.v_mps = last.state.w_radps = last.state.left_mps = last.state.right_mps = 0.0;
  pub.publish(last.state);
  spdlog::info("latency capture->wheels, steps on a new pose: {}; on the loop's tick: {}", latency_pose.summary(),
               latency_tick.summary());
  spdlog::info("loop: {} wake-ups for {} steps", wakeups, steps);
  spdlog::info("robot {} stopped (motors off)", cfg.app.id);
  return stop_requested() && exit_code == kExitOk ? kExitOk : exit_code;
}

void add_config_reference_command(CLI::App& app, CliContext& ctx) {
  auto* ref = app.add_subcommand("config-reference",
                                 "print every key of a robot config's [control], [leader] and [safety] tables, with "
                                 "unit, default and accepted values (the text of docs/CONFIG.md)");
  ref->callback([&ctx] {
    ctx.action = [] {
      std::fputs(model::config_reference_markdown().c_str(), stdout);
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

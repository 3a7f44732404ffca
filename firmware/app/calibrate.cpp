#include "jetswarm/fw/calibrate.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <memory>

#include "jetswarm/bus/topics.hpp"
#include "jetswarm/calibration/calibration_file.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/fw/robot_wheels.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::fw {

namespace {

// The programme's Rig over the bus: duties to the motor board (or, on the sim board, to wheels/<id>/ for
// the world's motor model), own poses from `poses`, and the latched e-stop.
class BusRig final : public calibration::Rig {
 public:
  BusRig(const RunConfig& cfg, bus::Subscriber& sub, RobotWheels& wheels)
      : cfg_(cfg), sub_(sub), wheels_(wheels), clock_(cfg.app.clock) {}
  ~BusRig() override { stop(); }

  bool drive(double left, double right, double duration_s) override {
    if (!set(left, right)) return false;
    const double until = monotonic_s() + duration_s;
    while (true) {
      if (stop_requested()) return fail("interrupted (SIGINT/SIGTERM)");
      const double left_s = until - monotonic_s();
      if (left_s <= 0.0) return true;
      bus::Latest latest;
      try {
        latest = sub_.poll_latest(std::chrono::milliseconds(std::max(1L, std::lround(left_s * 1e3))));
      } catch (const zmq::error_t& e) {
        if (e.num() != EINTR) return fail(std::string("bus: ") + e.what());
        continue;  // a signal: the next pass sees the stop request
      }
      const double now = monotonic_s();
      if (const auto* e = bus::find<bus::EstopCmd>(latest, bus::kEstopTopic); e != nullptr && e->engaged())
        return fail("e-stop engaged (release it with swarmctl and run swarm-fw calibrate again)");
      if (const auto* p = bus::find<bus::Poses>(latest, bus::kPosesTopic)) {
        clock_.observe(p->capture_time_s, now);
        for (const auto& r : p->robots) {
          if (r.id != cfg_.app.id || r.lost) continue;
          newest_ = calibration::PoseSample{clock_.to_local(p->capture_time_s), {r.x_m, r.y_m, r.heading_rad}};
        }
      }
    }
  }
  std::optional<calibration::PoseSample> newest_pose() const override { return newest_; }
  double now_s() const override { return monotonic_s(); }
  void stop() override { (void)wheels_.stop(); }
  std::string interruption() const override { return why_; }

 private:
  bool fail(std::string why) {
    why_ = std::move(why);
    stop();
    return false;
  }
  bool set(double left_duty, double right_duty) {
    const auto r = wheels_.set_duties(left_duty, right_duty);
    return r ? true : fail("motor board: " + r.error().message);
  }

  const RunConfig& cfg_;
  bus::Subscriber& sub_;
  RobotWheels& wheels_;
  ClockSync clock_;
  std::optional<calibration::PoseSample> newest_;
  std::string why_ = "interrupted";
};

std::string local_time() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S %z", std::localtime(&t));
  return buf;
}

}  // namespace

int calibrate_robot(const RunConfig& cfg, const GlobalOptions& global, const CalibrateArgs& args) {
  const std::string out_path = args.out_path.empty() ? calibration::kDefaultCalibrationPath : args.out_path;
  zmq::context_t context(1);
  bus::SocketOptions options;
  options.curve = cfg.curve;
  bus::Subscriber sub(context, cfg.backend, options);
  sub.subscribe(bus::kPosesTopic);
  sub.subscribe(bus::kEstopTopic);

  auto wheels = RobotWheels::open(cfg, hardware_options(global), context);
  if (!wheels) {
    spdlog::error("{}", wheels.error().message);
    return kExitFailed;
  }

  calibration::ProgrammeConfig programme;
  programme.area_width_m = args.area_width_m;
  programme.area_height_m = args.area_height_m;
  if (args.center_x_m && args.center_y_m) programme.area_center_m = Vec2{*args.center_x_m, *args.center_y_m};
  programme.max_duty = args.max_duty;
  programme.prior_half_separation_m = cfg.app.control.robot.half_separation_m;
  programme.pose_timeout_s = std::min(programme.pose_timeout_s, cfg.app.control.robot.pose_timeout_s);

  std::printf(
      "swarm-fw calibrate: robot %d on the %s board; spins and straight runs inside %.2f m x %.2f m "
      "(Ctrl-C stops)\n",
      cfg.app.id, std::string(board_kind_name(cfg.board.kind)).c_str(), args.area_width_m, args.area_height_m);
  std::fflush(stdout);
  calibration::Outcome out;
  {
    BusRig rig(cfg, sub, *wheels.value());
    out = calibration::calibrate_to_file(
        rig, programme, out_path,
        "swarm-fw calibrate, robot " + std::to_string(cfg.app.id) + ", " + local_time() + "\n" + version_string());
  }  // the rig stops the motors
  std::fputs(calibration::report(out).c_str(), stdout);
  if (!out.ok) {
    std::fprintf(stderr, "swarm-fw calibrate: %s; %s left as it was\n", out.error.c_str(), out_path.c_str());
    return stop_requested() ? kExitInterrupted : kExitFailed;
  }
  std::printf("written to %s (the previous one, if any, kept as %s.bak)\n", out_path.c_str(), out_path.c_str());
  return kExitOk;
}

std::optional<calibration::CalibrationFile> load_run_calibration(const std::string& configured_path,
                                                                 const std::string& default_path) {
  if (!configured_path.empty()) return calibration::load_calibration_file(configured_path);
  std::error_code ec;
  if (std::filesystem::exists(default_path, ec)) return calibration::load_calibration_file(default_path);
  return std::nullopt;
}

void apply_calibration(const calibration::CalibrationFile& file, RunConfig& config) {
  config.board.left = file.left;
  config.board.right = file.right;
  config.app.control.robot.half_separation_m = file.half_separation_m;
}

void add_calibrate_command(CLI::App& app, CliContext& ctx) {
  auto args = std::make_shared<CalibrateArgs>();
  auto* cal = app.add_subcommand("calibrate",
                                 "measure each wheel's gain, dead band and top speed and the wheel separation with "
                                 "the camera (robot in view, broker running; needs --config); writes the "
                                 "calibration file");
  cal->add_option("-o,--out", args->out_path, "calibration file to write")
      ->default_str(calibration::kDefaultCalibrationPath);
  cal->add_option("--area-width", args->area_width_m, "metres of floor the robot may use along world x")
      ->check(finite_number())
      ->capture_default_str()
      ->check(CLI::Range(0.5, 10.0));
  cal->add_option("--area-height", args->area_height_m, "metres along world y")
      ->check(finite_number())
      ->capture_default_str()
      ->check(CLI::Range(0.5, 10.0));
  cal->add_option("--center-x", args->center_x_m, "the area's centre, world x (default: the start position)")
      ->check(finite_number());
  cal->add_option("--center-y", args->center_y_m, "the area's centre, world y")->check(finite_number());
  cal->add_option("--max-duty", args->max_duty, "largest duty the programme commands")
      ->check(finite_number())
      ->capture_default_str()
      ->check(CLI::Range(0.3, 1.0));
  cal->callback([&ctx, args] {
    ctx.action = [&ctx, args] {
      if (ctx.global.config_path.empty()) {
        std::fprintf(stderr, "swarm-fw calibrate: --config FILE is required (the robot's id, bus and board)\n");
        return kExitBadInput;
      }
      if (args->center_x_m.has_value() != args->center_y_m.has_value()) {
        std::fprintf(stderr, "swarm-fw calibrate: give both --center-x and --center-y, or neither\n");
        return kExitBadInput;
      }
      RunConfig cfg = load_run_config(ctx.global.config_path);
      cfg.board = resolve_board_config(ctx.global);
      return calibrate_robot(cfg, ctx.global, *args);
    };
  });
}

}  // namespace jetswarm::fw

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "jetswarm/calibration/calibration.hpp"
#include "jetswarm/calibration/calibration_file.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/control/wheels.hpp"
#include "jetswarm/sim/scenario.hpp"
#include "jetswarm/sim/world.hpp"

namespace cal = jetswarm::calibration;
namespace sim = jetswarm::sim;
using jetswarm::Pose2;

namespace {

// The robots' true motors: gain (m/s per duty above the dead band), dead band, true half separation.
struct Motors {
  double left_gain_mps_per_duty;
  double right_gain_mps_per_duty;
  double left_dead_band;
  double right_dead_band;
  double half_separation_m;
};

constexpr double kNominalHalfSeparation_m = 0.06;  // what the robot's config says

// The camera of scenarios/demo_swarm_obstacle.toml: 30 Hz, 60 ms latency, 5 mm and 0.5 deg noise.
sim::Scenario scenario(const Motors& m, std::uint64_t seed, Pose2 start = {0.5, 0.5, 0.5}) {
  std::ostringstream os;
  os << "name = \"calibration\"\nseed = " << seed << "\nduration_s = 100.0\n"
     << "[camera]\nrate_hz = 30.0\nlatency_s = 0.06\nnoise_xy_m = 0.005\nnoise_heading_deg = 0.5\n"
     << "[robot]\nhalf_separation_m = " << kNominalHalfSeparation_m << "\n"
     << "[[robots]]\nid = 1\nstart = [" << start.x_m << ", " << start.y_m << ", "
     << start.heading_rad * 180.0 / jetswarm::kPi << "]\n"
     << "wheel_gain = [" << m.left_gain_mps_per_duty / sim::kMotorMpsPerDuty << ", "
     << m.right_gain_mps_per_duty / sim::kMotorMpsPerDuty << "]\n"
     << "wheel_dead_band = [" << m.left_dead_band << ", " << m.right_dead_band << "]\n"
     << "half_separation_m = " << m.half_separation_m << "\n"
     << "[leader]\nid = 1\ntask = \"goal\"\ngoal_m = [1.0, 1.0]\nspeed_mps = 0.1\n";
  return sim::parse_scenario(os.str(), "calibration-test");
}

// The simulator's World in-process on a simulated clock, 1 ms physics steps: the Rig swarm-fw calibrate
// drives over the bus, here without a bus.
class WorldRig final : public cal::Rig {
 public:
  explicit WorldRig(const sim::Scenario& sc) : world_(sc, 0.0) {}

  bool drive(double left, double right, double duration_s) override {
    if (interrupt_at_s && now_s() >= *interrupt_at_s) return false;
    const auto end = tick_ + static_cast<long>(std::lround(duration_s * 1e3));
    left_ = left;
    right_ = right;
    max_abs_duty = std::max({max_abs_duty, std::abs(left), std::abs(right)});
    while (tick_ < end) advance();
    return true;
  }
  std::optional<cal::PoseSample> newest_pose() const override { return newest_; }
  double now_s() const override { return static_cast<double>(tick_) * 1e-3; }
  void stop() override {
    left_ = right_ = 0.0;
    ++stops;
  }
  std::string interruption() const override { return "interrupted (Ctrl-C)"; }

  // Open loop: the duties for two wheel speeds through a calibration, for duration_s.
  void drive_speeds(double left_mps, double right_mps, const jetswarm::drivers::WheelCalibration& l,
                    const jetswarm::drivers::WheelCalibration& r, double duration_s) {
    drive(jetswarm::drivers::duty_for_speed(left_mps, l), jetswarm::drivers::duty_for_speed(right_mps, r), duration_s);
  }

  const Pose2& truth() const { return world_.truth()[0]; }
  double left_duty() const { return left_; }
  double right_duty() const { return right_; }

  std::optional<double> interrupt_at_s;
  std::optional<double> camera_blind_after_s;
  double max_abs_duty = 0.0;
  double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9;  // the true axle centre's extent
  int stops = 0;

 private:
  void advance() {
    world_.set_wheel_duties(1, left_, right_, now_s());
    ++tick_;
    world_.advance_to(now_s());
    for (const auto& f : world_.frames_due(now_s())) {
      if (camera_blind_after_s && f.measured.capture_time_s > *camera_blind_after_s) continue;
      const auto& p = f.measured.robots.at(0);
      newest_ = cal::PoseSample{f.measured.capture_time_s, {p.x_m, p.y_m, p.heading_rad}};
    }
    const auto& t = truth();
    min_x = std::min(min_x, t.x_m);
    max_x = std::max(max_x, t.x_m);
    min_y = std::min(min_y, t.y_m);
    max_y = std::max(max_y, t.y_m);
  }

  sim::World world_;
  long tick_ = 0;
  double left_ = 0.0;
  double right_ = 0.0;
  std::optional<cal::PoseSample> newest_;
};

cal::ProgrammeConfig programme() {
  cal::ProgrammeConfig c;
  c.prior_half_separation_m = kNominalHalfSeparation_m;
  return c;
}

// Drives "1 m straight" open loop: v for 1 m / v through the calibrations, no camera. Returns the truth.
Pose2 straight_metre(const Motors& m, const jetswarm::drivers::WheelCalibration& left,
                     const jetswarm::drivers::WheelCalibration& right, double half_separation_m) {
  WorldRig rig(scenario(m, 3, {0.0, 0.0, 0.0}));
  const double v_mps = 0.2;
  const auto w = jetswarm::control::to_wheels({v_mps, 0.0}, half_separation_m, 1.0);
  rig.drive_speeds(w.left_mps, w.right_mps, left, right, 1.0 / v_mps);
  rig.stop();
  return rig.truth();
}

const Motors kCases[] = {
    // gains off by up to 20 % (0.5 nominal), dead bands up to 15 %, separation off by 10 %
    {0.60, 0.40, 0.10, 0.15, 0.066},
    {0.42, 0.58, 0.15, 0.05, 0.054},
    {0.55, 0.50, 0.00, 0.12, 0.060},
};

}  // namespace

TEST_CASE("given biased wheels in the simulated world, calibration recovers gains, dead bands and separation") {
  // Three robots, ten camera-noise seeds each; the worst error of each kind is reported.
  double worst_gain = 0.0, worst_ratio = 0.0, worst_dead_band = 0.0, worst_separation = 0.0, longest_s = 0.0;
  for (const auto& m : kCases) {
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      CAPTURE(m.left_gain_mps_per_duty);
      CAPTURE(m.right_gain_mps_per_duty);
      CAPTURE(seed);
      WorldRig rig(scenario(m, seed));
      const auto out = cal::run_calibration(rig, programme());
      INFO(cal::report(out));
      REQUIRE(out.ok);
      const auto& f = out.fit;
      const double left_gain_error = f.left.gain_mps_per_duty / m.left_gain_mps_per_duty - 1.0;
      const double right_gain_error = f.right.gain_mps_per_duty / m.right_gain_mps_per_duty - 1.0;
      const double ratio_error = (f.left.gain_mps_per_duty / f.right.gain_mps_per_duty) /
                                     (m.left_gain_mps_per_duty / m.right_gain_mps_per_duty) -
                                 1.0;
      const double separation_error = f.half_separation_m / m.half_separation_m - 1.0;
      CHECK(std::abs(left_gain_error) < 0.01);  // the tolerances
      CHECK(std::abs(right_gain_error) < 0.01);
      CHECK(std::abs(ratio_error) < 0.005);
      CHECK(std::abs(f.left.dead_band_duty - m.left_dead_band) < 0.02);
      CHECK(std::abs(f.right.dead_band_duty - m.right_dead_band) < 0.02);
      CHECK(std::abs(separation_error) < 0.03);
      CHECK(out.driven_s < 60.0);
      // The true axle centre stays inside the 1 m square centred on the start (0.5, 0.5).
      CHECK(rig.min_x >= 0.0);
      CHECK(rig.max_x <= 1.0);
      CHECK(rig.min_y >= 0.0);
      CHECK(rig.max_y <= 1.0);
      CHECK(rig.left_duty() == 0.0);  // motors off at the end
      CHECK(rig.right_duty() == 0.0);
      worst_gain = std::max({worst_gain, std::abs(left_gain_error), std::abs(right_gain_error)});
      worst_ratio = std::max(worst_ratio, std::abs(ratio_error));
      worst_dead_band = std::max({worst_dead_band, std::abs(f.left.dead_band_duty - m.left_dead_band),
                                  std::abs(f.right.dead_band_duty - m.right_dead_band)});
      worst_separation = std::max(worst_separation, std::abs(separation_error));
      longest_s = std::max(longest_s, out.driven_s);
    }
  }
  MESSAGE("worst of 30 runs: gain " << worst_gain * 100 << " %, left/right ratio " << worst_ratio * 100
                                    << " %, dead band " << worst_dead_band << " duty, separation "
                                    << worst_separation * 100 << " %, longest programme " << longest_s << " s");
}

TEST_CASE("open loop, a calibrated robot drives 1 m within 5 cm of the line and an uncalibrated one does not") {
  const Motors m = kCases[0];
  WorldRig rig(scenario(m, 21));
  const auto out = cal::run_calibration(rig, programme());
  REQUIRE(out.ok);
  const Pose2 calibrated = straight_metre(m, cal::to_wheel_calibration(out.fit.left),
                                          cal::to_wheel_calibration(out.fit.right), out.fit.half_separation_m);
  const Pose2 uncalibrated = straight_metre(m, {}, {}, kNominalHalfSeparation_m);  // the defaults: 0.5, no dead band
  MESSAGE("after 1 m open loop: calibrated " << calibrated.x_m << " m along, " << calibrated.y_m
                                             << " m off the line; uncalibrated " << uncalibrated.x_m << " m along, "
                                             << uncalibrated.y_m << " m off");
  CHECK(std::abs(calibrated.y_m) < 0.05);
  CHECK(std::abs(calibrated.x_m - 1.0) < 0.05);
  CHECK(std::abs(uncalibrated.y_m) > 0.15);
}

TEST_CASE("an interrupted calibration stops the motors and leaves the calibration file as it was") {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-cal-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "calibration.toml").string();
  { std::ofstream(path) << "# the previous calibration\n"; }
  WorldRig rig(scenario(kCases[0], 5));
  rig.interrupt_at_s = 8.0;
  const auto out = cal::calibrate_to_file(rig, programme(), path, "test");
  CHECK_FALSE(out.ok);
  CHECK(out.error.find("interrupted") != std::string::npos);
  CHECK(rig.stops >= 1);
  CHECK(rig.left_duty() == 0.0);
  CHECK(rig.right_duty() == 0.0);
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  CHECK(first == "# the previous calibration");
  CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("a stale pose stops the programme with the motors off") {
  WorldRig rig(scenario(kCases[1], 6));
  rig.camera_blind_after_s = 6.0;
  const auto out = cal::run_calibration(rig, programme());
  CHECK_FALSE(out.ok);
  CHECK(out.error.find("pose stale") != std::string::npos);
  CHECK(rig.left_duty() == 0.0);
  CHECK(rig.right_duty() == 0.0);
}

TEST_CASE("a robot started at the area's edge is stopped before it leaves the area") {
  // Runs planned longer than the area (as a wrong plan would be): the guard, which watches the newest pose
  // and the latency since, has to stop the robot inside.
  WorldRig rig(scenario(kCases[0], 8, {0.5, 0.5, 0.0}));
  auto cfg = programme();
  cfg.area_center_m = jetswarm::Vec2{0.3, 0.5};
  cfg.straight_length_m = 1.6;
  cfg.plan_margin_m = -1.0;
  const auto out = cal::run_calibration(rig, cfg);
  CHECK_FALSE(out.ok);
  CHECK(out.error.find("leave the calibration area") != std::string::npos);
  CHECK(rig.min_x >= cfg.area_center_m->x() - 0.5);
  CHECK(rig.max_x <= cfg.area_center_m->x() + 0.5);
  CHECK(rig.left_duty() == 0.0);
}

TEST_CASE("the calibration file round-trips, is written atomically and keeps the previous one as .bak") {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-calfile-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "calibration.toml").string();
  cal::Fit fit;
  fit.left = {0.61, 0.1, 0.54, 1.0};
  fit.right = {0.41, 0.15, 0.35, 1.0};
  fit.half_separation_m = 0.066;
  REQUIRE(cal::write_calibration_file(path, cal::calibration_toml(fit, "first")) == "");
  fit.left.gain_mps_per_duty = 0.62;
  REQUIRE(cal::write_calibration_file(path, cal::calibration_toml(fit, "second")) == "");
  const auto now = cal::load_calibration_file(path);
  CHECK(now.left.gain_mps_per_duty == doctest::Approx(0.62));
  CHECK(now.right.dead_band_duty == doctest::Approx(0.15));
  CHECK(now.half_separation_m == doctest::Approx(0.066));
  CHECK(cal::load_calibration_file(path + ".bak").left.gain_mps_per_duty == doctest::Approx(0.61));
  CHECK_FALSE(std::filesystem::exists(path + ".tmp"));
  CHECK(cal::write_calibration_file((dir / "no" / "such" / "dir.toml").string(), "x").find("cannot write") == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("a bad calibration file is refused with a message naming the key") {
  const std::string good =
      "version = 1\nhalf_separation_m = 0.06\n[left]\ngain_mps_per_duty = 0.5\ndead_band_duty = 0.1\n"
      "[right]\ngain_mps_per_duty = 0.5\ndead_band_duty = 0.1\n";
  CHECK_NOTHROW(cal::parse_calibration(good, "cal.toml"));
  auto refused = [](const std::string& text) {
    try {
      cal::parse_calibration(text, "cal.toml");
    } catch (const jetswarm::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  CHECK(refused(with("dead_band_duty = 0.1\n[right]", "dead_band_duty = 1.2\n[right]")).find("left.dead_band_duty") !=
        std::string::npos);
  CHECK(refused(with("[right]\ngain_mps_per_duty = 0.5", "[right]\ngain_mps_per_duty = -0.5"))
            .find("right.gain_mps_per_duty") != std::string::npos);
  CHECK(refused(with("half_separation_m = 0.06", "half_separation_m = 0.6")).find("half_separation_m") !=
        std::string::npos);
  CHECK(refused(with("version = 1", "version = 2")).find("version") != std::string::npos);
  CHECK(refused(with("[left]\n", "[left]\ngian = 1\n")).find("left.gian") != std::string::npos);
  CHECK(refused(with("[right]\ngain_mps_per_duty = 0.5\n", "[right]\n")).find("right.gain_mps_per_duty") !=
        std::string::npos);
}

TEST_CASE("with the calibration the firmware never sends a duty inside the dead band") {
  jetswarm::drivers::WheelCalibration c;
  c.gain_mps_per_duty = 0.4;
  c.dead_band_duty = 0.15;
  for (double v = -0.5; v <= 0.5; v += 0.0005) {
    const double duty = jetswarm::drivers::duty_for_speed(v, c);
    CHECK((duty == 0.0 || std::abs(duty) > c.dead_band_duty));
  }
  // And the world's motor model turns those duties back into the speeds asked for.
  CHECK(sim::motor_speed_mps(jetswarm::drivers::duty_for_speed(0.2, c), 0.4 / sim::kMotorMpsPerDuty, 0.15, 1e9) ==
        doctest::Approx(0.2));
}

TEST_CASE("the world's motor model: dead band, gain and top speed per wheel, m/s commands as before") {
  CHECK(sim::motor_speed_mps(0.1, 1.2, 0.15, 1e9) == 0.0);
  CHECK(sim::motor_speed_mps(-0.5, 1.2, 0.1, 1e9) == doctest::Approx(-0.5 * 1.2 * 0.4));
  CHECK(sim::motor_speed_mps(1.0, 1.2, 0.1, 0.3) == doctest::Approx(0.3));
  const auto sc = scenario({0.5, 0.5, 0.0, 0.0, 0.06}, 1, {0, 0, 0});
  sim::World world(sc, 0.0);
  world.set_wheels(1, 0.2, 0.2, 0.0);
  world.advance_to(0.5);
  CHECK(world.truth()[0].x_m == doctest::Approx(0.1));
  REQUIRE_THROWS_WITH_AS(sim::parse_scenario("name = \"x\"\nduration_s = 1.0\n[[robots]]\nid = 1\nstart = [0, 0, 0]\n"
                                             "wheel_dead_band = [0.1, 1.5]\n[leader]\nid = 1\ntask = \"goal\"\n"
                                             "goal_m = [1.0, 1.0]\nspeed_mps = 0.1\n",
                                             "bad.toml"),
                         doctest::Contains("wheel_dead_band"), jetswarm::ConfigError);
}

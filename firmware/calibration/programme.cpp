#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>

#include "jetswarm/calibration/calibration.hpp"

namespace jetswarm::calibration {

namespace {

// Why the programme stopped early; carried out of the nested loops.
struct Abort {
  std::string why;
};

class Programme {
 public:
  Programme(Rig& rig, const ProgrammeConfig& cfg) : rig_(rig), cfg_(cfg) {}

  Outcome run() {
    Outcome out;
    try {
      wait_for_first_pose();
      const Pose2 start = newest().pose;
      center_ = cfg_.area_center_m.value_or(start.position());
      if (!inside(start.position(), 0.0))
        throw Abort{"the robot starts outside the calibration area; place it inside or move the area"};
      first_command_s_ = rig_.now_s();
      update_plan_fit();
      spins();
      straights();
      stop_and_settle();
    } catch (const Abort& a) {
      out.error = a.why;
    }
    rig_.stop();
    out.driven_s = first_command_s_ ? rig_.now_s() - *first_command_s_ : 0.0;
    out.segments = segments_;
    for (const auto& s : segments_) out.motions.push_back(measure_motion(poses_, s.window_begin_s, s.window_end_s));
    out.poses = poses_;
    if (!out.error.empty()) return out;
    const auto fit = fit_wheels(out.segments, out.motions, std::nullopt, cfg_.max_duty);
    if (!fit) {
      out.error = "the fit failed: too few segments with motion (is the robot on the floor and in view?)";
      return out;
    }
    out.fit = *fit;
    out.ok = true;
    return out;
  }

 private:
  const PoseSample& newest() const { return poses_.back(); }

  void poll() {
    const auto p = rig_.newest_pose();
    if (p && (poses_.empty() || p->capture_time_s > poses_.back().capture_time_s)) poses_.push_back(*p);
  }

  // One step of commanded duties, with the checks every step of the programme makes.
  void step(double left, double right) {
    left = std::clamp(left, -cfg_.max_duty, cfg_.max_duty);
    right = std::clamp(right, -cfg_.max_duty, cfg_.max_duty);
    if (!rig_.drive(left, right, cfg_.step_s)) throw Abort{rig_.interruption()};
    poll();
    const double age_s = rig_.now_s() - newest().capture_time_s;
    if (age_s > cfg_.pose_timeout_s) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "pose stale: the newest is %.0f ms old (limit %.0f ms)", age_s * 1e3,
                    cfg_.pose_timeout_s * 1e3);
      throw Abort{buf};
    }
    // Where the robot is now (the pose is a latency old) and where it would be a little later.
    const Twist t = predicted_motion(plan_, left, right);
    const Pose2 now = integrate_unicycle(newest().pose, t, age_s + 2.0 * cfg_.step_s);
    if (!inside(now.position(), cfg_.guard_margin_m)) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "stopped: the robot would leave the calibration area (at %.3f, %.3f m)", now.x_m,
                    now.y_m);
      throw Abort{buf};
    }
  }

  void wait_for_first_pose() {
    const double t0 = rig_.now_s();
    while (true) {
      if (!rig_.drive(0.0, 0.0, cfg_.step_s)) throw Abort{rig_.interruption()};
      poll();
      if (!poses_.empty() && rig_.now_s() - newest().capture_time_s < cfg_.pose_timeout_s) return;
      if (rig_.now_s() - t0 > cfg_.first_pose_timeout_s)
        throw Abort{"no pose of this robot from the camera (is it in view, and the broker running?)"};
    }
  }

  bool inside(const Vec2& p, double margin) const {
    return std::abs(p.x() - center_.x()) <= 0.5 * cfg_.area_width_m - margin &&
           std::abs(p.y() - center_.y()) <= 0.5 * cfg_.area_height_m - margin;
  }

  void stop_and_settle() {
    const double until = rig_.now_s() + cfg_.pause_s;
    while (rig_.now_s() < until) step(0.0, 0.0);
  }

  // Drives constant duties until done(elapsed_s) (or max_s); records the part after settle_s as a segment.
  void segment(const std::string& kind, double left, double right, const std::function<bool(double)>& done,
               double max_s) {
    const double t0 = rig_.now_s();
    while (rig_.now_s() - t0 < max_s && !done(rig_.now_s() - t0)) step(left, right);
    segments_.push_back({kind, left, right, t0 + cfg_.settle_s, rig_.now_s()});
  }

  void update_plan_fit() {
    std::vector<Motion> motions;
    for (const auto& s : segments_) motions.push_back(measure_motion(poses_, s.window_begin_s, s.window_end_s));
    FitPrior prior{cfg_.prior_gain_mps_per_duty, 0.05, cfg_.prior_half_separation_m};
    plan_ = fit_wheels(segments_, motions, prior, cfg_.max_duty)
                .value_or(Fit{{prior.gain_mps_per_duty, 0.05, 1e9, cfg_.max_duty},
                              {prior.gain_mps_per_duty, 0.05, 1e9, cfg_.max_duty},
                              prior.half_separation_m});
  }

  void spins() {
    for (const double u : cfg_.spin_duties) {
      for (const double sign : {1.0, -1.0}) {  // counter-clockwise, then back
        stop_and_settle();
        segment(
            "spin", -sign * u, sign * u,
            [&](double elapsed_s) { return elapsed_s >= cfg_.settle_s + cfg_.spin_window_s; },
            cfg_.settle_s + cfg_.spin_window_s + 1.0);
      }
      update_plan_fit();
    }
  }

  // Turns in place to `target_rad`, stopping on the heading predicted from the newest (latency-old) pose.
  void turn_to(double target_rad) {
    const double u = 0.45;
    const double sign = wrap_angle(target_rad - newest().pose.heading_rad) > 0.0 ? 1.0 : -1.0;
    auto reached = [&](double /*elapsed_s*/) {
      const Twist t = predicted_motion(plan_, -sign * u, sign * u);
      const double heading = newest().pose.heading_rad + t.w_radps * (rig_.now_s() - newest().capture_time_s);
      return sign * wrap_angle(target_rad - heading) < 0.02;
    };
    stop_and_settle();
    segment("turn", -sign * u, sign * u, reached, 4.0);
  }

  // Duties for a straight run at `u`: the wheel that is slower at u gets u, the other the duty that matches
  // its speed under the current fit (so the robot goes nearly straight and stays in the area).
  std::pair<double, double> straight_duties(double u) const {
    const double speed = std::min(plan_.left.gain_mps_per_duty * (u - plan_.left.dead_band_duty),
                                  plan_.right.gain_mps_per_duty * (u - plan_.right.dead_band_duty));
    return {std::min(u, plan_.left.dead_band_duty + speed / plan_.left.gain_mps_per_duty),
            std::min(u, plan_.right.dead_band_duty + speed / plan_.right.gain_mps_per_duty)};
  }

  // Distance from p along direction d to the planning boundary.
  double room_along(const Vec2& p, const Vec2& d) const {
    double room = 1e9;
    const double hx = 0.5 * cfg_.area_width_m - cfg_.plan_margin_m, hy = 0.5 * cfg_.area_height_m - cfg_.plan_margin_m;
    if (std::abs(d.x()) > 1e-9) room = std::min(room, ((d.x() > 0 ? hx : -hx) - (p.x() - center_.x())) / d.x());
    if (std::abs(d.y()) > 1e-9) room = std::min(room, ((d.y() > 0 ? hy : -hy) - (p.y() - center_.y())) / d.y());
    return std::max(0.0, room);
  }

  void straight(double u) {
    if (u < std::max(plan_.left.dead_band_duty, plan_.right.dead_band_duty) + 0.05) return;  // would barely move
    // Run through the area's centre: forward or backward, whichever points at it; turn first when the line
    // through the robot misses the centre (the runs before curved it away).
    stop_and_settle();  // stopped, the newest pose is where the robot is
    Pose2 p = newest().pose;
    Vec2 to_center = center_ - p.position();
    if (to_center.norm() > 0.05) {
      const double dir = p.heading_rad + (unit(p.heading_rad).dot(to_center) >= 0.0 ? 0.0 : kPi);
      const double miss_m = std::abs(cross(unit(dir), to_center));
      if (miss_m > 0.05) {
        const double face = std::atan2(to_center.y(), to_center.x());
        // Face the centre or turn the back to it, whichever is the smaller turn.
        const double target = std::abs(wrap_angle(face - p.heading_rad)) <= 0.5 * kPi ? face : wrap_angle(face + kPi);
        turn_to(target);
        update_plan_fit();
        stop_and_settle();
        p = newest().pose;
        to_center = center_ - p.position();
      }
    }
    const double sign = unit(p.heading_rad).dot(to_center) >= 0.0 ? 1.0 : -1.0;
    const Vec2 d = sign * unit(p.heading_rad);
    const double wanted = std::max(0.0, d.dot(to_center)) + 0.5 * cfg_.straight_length_m;
    const double length = std::min(wanted, room_along(p.position(), d));
    if (length < 0.1) return;
    // The first run has equal duties: the spins say little about which wheel is faster, and a guess from the
    // prior can put one wheel at its dead band. It curves, which is what tells the wheels apart.
    const auto [left, right] = straight_seen_ ? straight_duties(u) : std::pair{u, u};
    const Vec2 from = p.position();
    const double v = std::max(0.02, std::abs(predicted_motion(plan_, left, right).v_mps));
    // Done at the length, or when the run has curved by kMaxCurve_rad (enough to measure, and a curving run
    // never reaches the length).
    constexpr double kMaxCurve_rad = 0.6;
    auto done = [&, v](double /*elapsed_s*/) {
      const double age = rig_.now_s() - newest().capture_time_s;
      return (newest().pose.position() - from).norm() + v * age >= length ||
             std::abs(wrap_angle(newest().pose.heading_rad - p.heading_rad)) > kMaxCurve_rad;
    };
    segment("straight", sign * left, sign * right, done, 1.5 * length / v + 1.0);
    straight_seen_ = true;
    update_plan_fit();
  }

  void straights() {
    for (const double u : cfg_.straight_duties)
      for (int k = 0; k < cfg_.straight_runs_per_duty; ++k) straight(u);
  }

  Rig& rig_;
  const ProgrammeConfig& cfg_;
  Vec2 center_ = Vec2::Zero();
  std::vector<PoseSample> poses_;
  std::vector<Segment> segments_;
  Fit plan_;
  std::optional<double> first_command_s_;
  bool straight_seen_ = false;
};

}  // namespace

Outcome run_calibration(Rig& rig, const ProgrammeConfig& config) { return Programme(rig, config).run(); }

drivers::WheelCalibration to_wheel_calibration(const WheelFit& fit, const drivers::WheelCalibration& base) {
  drivers::WheelCalibration c = base;
  c.gain_mps_per_duty = fit.gain_mps_per_duty;
  c.dead_band_duty = fit.dead_band_duty;
  c.max_duty = fit.max_duty;
  c.trim = 0.0;  // the gains carry the left/right difference
  return c;
}

std::string report(const Outcome& o) {
  char buf[1024];
  if (!o.ok) {
    std::snprintf(buf, sizeof buf, "calibration stopped after %.1f s (motors off): %s\n", o.driven_s, o.error.c_str());
    return buf;
  }
  const auto& f = o.fit;
  std::snprintf(buf, sizeof buf,
                "calibration: %zu segments (%d used) in %.1f s of driving\n"
                "  left : gain %.4f m/s per duty, dead band %.3f, top speed %.3f m/s (max duty %.2f)\n"
                "  right: gain %.4f m/s per duty, dead band %.3f, top speed %.3f m/s (max duty %.2f)\n"
                "  left/right gain ratio %.4f; wheel separation %.4f m\n"
                "  residuals (rms over segments): speed %.2f mm/s, turn rate %.2f mrad/s%s\n",
                o.segments.size(), f.segments_used, o.driven_s, f.left.gain_mps_per_duty, f.left.dead_band_duty,
                f.left.top_speed_mps, f.left.max_duty, f.right.gain_mps_per_duty, f.right.dead_band_duty,
                f.right.top_speed_mps, f.right.max_duty, f.left.gain_mps_per_duty / f.right.gain_mps_per_duty,
                2.0 * f.half_separation_m, f.rms_v_residual_mps * 1e3, f.rms_w_residual_radps * 1e3,
                f.saturated ? "\n  the motors saturate below full duty: max duty limited to the top speed" : "");
  return buf;
}

}  // namespace jetswarm::calibration

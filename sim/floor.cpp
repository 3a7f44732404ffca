#include "jetswarm/sim/floor.hpp"

#include <algorithm>
#include <cmath>

#include "jetswarm/control/wheels.hpp"

namespace jetswarm::sim {

namespace {
constexpr std::size_t kNoRobot = static_cast<std::size_t>(-1);
}  // namespace

World::World(const Scenario& scenario, double start_s)
    : sc_(scenario), wheels_(scenario.robots.size()), now_s_(start_s), next_capture_s_(start_s), rng_(scenario.seed) {
  for (std::size_t i = 0; i < sc_.robots.size(); ++i) {
    truth_.push_back(sc_.robots[i].start);
    at_s_.push_back(start_s);
    const auto id = static_cast<std::size_t>(std::max(sc_.robots[i].id, 0));
    if (index_of_id_.size() <= id) index_of_id_.resize(id + 1, kNoRobot);
    index_of_id_[id] = i;
  }
}

void World::set_command(int id, double left, double right, double now_s, bool duties) {
  if (id < 0 || static_cast<std::size_t>(id) >= index_of_id_.size()) return;
  const std::size_t i = index_of_id_[static_cast<std::size_t>(id)];
  if (i == kNoRobot) return;
  catch_up(i);  // the old command up to now, the new one from now on
  wheels_[i] = {left, right, now_s, duties, {}};
  wheels_[i].twist = commanded_twist(i);
}

void World::set_wheels(int id, double left_mps, double right_mps, double now_s) {
  set_command(id, left_mps, right_mps, now_s, false);
}

double motor_speed_mps(double duty, double gain, double dead_band_duty, double max_mps) {
  const double above = std::min(std::abs(duty), 1.0) - dead_band_duty;
  if (!(above > 0.0)) return 0.0;
  return std::copysign(std::min(kMotorMpsPerDuty * gain * above, max_mps), duty);
}

void World::set_wheel_duties(int id, double left_duty, double right_duty, double now_s) {
  set_command(id, left_duty, right_duty, now_s, true);
}

Twist World::twist_at(std::size_t i, double at_s) const {
  if (at_s - wheels_[i].stamp_s > wheel_timeout_s) return {};  // silent: the board stopped the motors
  return wheels_[i].twist;
}

Twist World::commanded_twist(std::size_t i) const {
  const auto& r = sc_.robots[i];
  const auto& w = wheels_[i];
  double l = r.left_gain * w.left_mps;
  double rr = r.right_gain * w.right_mps;
  if (w.duties) {
    l = motor_speed_mps(w.left_mps, r.left_gain, r.left_dead_band_duty, r.left_max_mps);
    rr = motor_speed_mps(w.right_mps, r.right_gain, r.right_dead_band_duty, r.right_max_mps);
  }
  return control::from_wheels(l, rr, r.half_separation_m.value_or(sc_.control.robot.half_separation_m));
}

void World::advance_to(double now_s) { now_s_ = std::max(now_s_, now_s); }

void World::catch_up(std::size_t i) const {
  const double from = at_s_[i];
  if (!(now_s_ > from)) return;
  at_s_[i] = now_s_;
  const auto& w = wheels_[i];
  // The board stops the motors wheel_timeout_s after the last command: no motion after that.
  const double until = std::min(now_s_, w.stamp_s + wheel_timeout_s);
  if (until > from) truth_[i] = integrate_unicycle(truth_[i], w.twist, until - from);
}

const std::vector<Pose2>& World::truth() const {
  for (std::size_t i = 0; i < truth_.size(); ++i) catch_up(i);
  return truth_;
}

std::vector<World::Frame> World::frames_due(double now_s) {
  const auto& cam = sc_.camera;
  // A camera does not queue the frames a slow host missed (--render on a loaded machine): skip them.
  if (next_capture_s_ < now_s - 2.0 / cam.rate_hz) {
    const auto missed = static_cast<std::uint64_t>((now_s - next_capture_s_) * cam.rate_hz);
    dropped_ += missed;
    frame_seq_ += missed;
    next_capture_s_ += static_cast<double>(missed) / cam.rate_hz;
  }
  // 1 ns of tolerance: simulated time steps by a float increment, and a frame due at 20 ms must not
  // slip to the next step because 20 x 1 ms rounds above 0.02.
  while (next_capture_s_ <= now_s + 1e-9) {
    // The frame shows the truth as last advanced, so it carries that time as its capture stamp (the
    // callers advance in small steps: one physics step in `run`, a millisecond poll in `world`).
    const double capture = now_s_;
    truth();  // every robot up to the capture
    next_capture_s_ += 1.0 / cam.rate_hz;
    const std::uint64_t seq = ++frame_seq_;
    if (uniform_(rng_) < cam.drop_probability) {
      ++dropped_;
      continue;
    }
    Frame f;
    // No draw without jitter: a scenario's noise is then the same sequence whatever its jitter key.
    f.deliver_s = capture + cam.latency_s + (cam.jitter_s > 0.0 ? cam.jitter_s * uniform_(rng_) : 0.0);
    f.measured.frame_seq = f.truth.frame_seq = seq;
    f.measured.capture_time_s = f.truth.capture_time_s = capture;
    f.truth.robots.reserve(truth_.size());
    f.measured.robots.reserve(truth_.size());
    for (std::size_t i = 0; i < truth_.size(); ++i) {
      bus::RobotPose t;
      t.id = static_cast<std::uint16_t>(sc_.robots[i].id);
      t.x_m = truth_[i].x_m;
      t.y_m = truth_[i].y_m;
      t.heading_rad = truth_[i].heading_rad;
      t.quality = 1.0;
      f.truth.robots.push_back(t);
      bus::RobotPose m = t;
      m.x_m += cam.noise_xy_m * gauss_(rng_);
      m.y_m += cam.noise_xy_m * gauss_(rng_);
      m.heading_rad = wrap_angle(m.heading_rad + cam.noise_heading_rad * gauss_(rng_));
      f.measured.robots.push_back(m);
    }
    // Jitter may reorder deliveries: keep the queue sorted by delivery time.
    auto at = in_flight_.end();
    while (at != in_flight_.begin() && std::prev(at)->deliver_s > f.deliver_s) --at;
    in_flight_.insert(at, std::move(f));
  }
  std::vector<Frame> due;
  while (!in_flight_.empty() && in_flight_.front().deliver_s <= now_s + 1e-9) {
    due.push_back(std::move(in_flight_.front()));
    in_flight_.pop_front();
  }
  return due;
}

bus::Obstacles World::obstacles(double now_s) const {
  bus::Obstacles o;
  o.stamp_s = now_s;
  for (const auto& c : sc_.obstacles) o.circles.push_back({c.center.x(), c.center.y(), c.radius_m});
  return o;
}

}  // namespace jetswarm::sim

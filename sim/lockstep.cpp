#include "jetswarm/sim/lockstep.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::sim {

Lockstep::Lockstep(const Scenario& scenario)
    : scenario_(scenario), world_(scenario_, 0.0), robots_(scenario_, RobotHost::sim_board_control(scenario_)) {
  newest_.resize(robots_.size());
  (void)robots_.deliver_to_all(world_.obstacles(0.0), 0.0);
  (void)robots_.deliver_to_all(robots_.resume_all(), 0.0);
}

void Lockstep::physics_step(double t, Published& out) {
  for (auto& f : world_.frames_due(t)) {
    (void)robots_.deliver_poses(f.measured, t);
    out.poses = std::move(f.measured);
  }
  for (const std::size_t i : robots_.step(t)) {
    const auto sent = robots_.board_duties(i, scenario_.control.robot.max_wheel_speed_mps);
    world_.set_wheel_duties(scenario_.robots[i].id, sent.left, sent.right, t);
    if (robots_.last(i).publish_state) newest_[i] = robots_.last(i).state;
  }
}

Lockstep::Published Lockstep::advance(const std::vector<bus::Message>& messages, double duration_s,
                                      std::vector<bool>* refused) {
  if (refused) refused->assign(messages.size(), false);
  for (std::size_t k = 0; k < messages.size(); ++k)
    if (!robots_.deliver_to_all(messages[k], time_s_) && refused) (*refused)[k] = true;
  Published out;
  for (auto& s : newest_) s.reset();
  const double rate = scenario_.timing.physics_rate_hz;
  // Periods that are no whole number of physics steps (1/30 s at 1 kHz) still add up: 60 of them are 2 s exactly.
  target_s_ += std::clamp(duration_s, 0.0, 60.0);
  const long long end = std::max(step_ + 1, std::llround(target_s_ * rate));
  for (; step_ < end; ++step_) {
    const double t = static_cast<double>(step_) / rate;
    physics_step(t, out);
    world_.advance_to(static_cast<double>(step_ + 1) / rate);
  }
  time_s_ = static_cast<double>(step_) / rate;
  for (auto& s : newest_)
    if (s) out.states.push_back(std::move(*s));
  const auto& truth = world_.truth();
  out.time_s = time_s_;
  out.truth.capture_time_s = time_s_;
  for (std::size_t i = 0; i < truth.size(); ++i)
    out.truth.robots.push_back({static_cast<std::uint16_t>(scenario_.robots[i].id), truth[i].x_m, truth[i].y_m,
                                wrap_angle(truth[i].heading_rad), 1.0, false});
  return out;
}

}  // namespace jetswarm::sim

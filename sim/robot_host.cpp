#include "jetswarm/sim/robot_host.hpp"

#include <spdlog/spdlog.h>

#include <cmath>

#include "jetswarm/drivers/wheel_drive.hpp"

namespace jetswarm::sim {

namespace {

// The message as a robot's bus would hand it over: encoded by the sender, decoded by the robot.
std::optional<bus::Message> through_codec(const bus::Message& message) {
  const bus::Buffer wire = bus::encode(message);
  auto decoded = bus::decode_message(bus::topic_of(message), {wire.data(), wire.size()});
  if (!decoded) {
    spdlog::warn("a simulated robot's decoder refused a message: {}", decoded.error().message());
    return std::nullopt;
  }
  return std::move(decoded).value();
}

}  // namespace

model::ControlConfig RobotHost::sim_board_control(const Scenario& sc) {
  model::ControlConfig c = sc.control;
  c.robot.wheel_stop_below_mps = drivers::WheelCalibration{}.stop_below_mps;
  return c;
}

RobotHost::Duties RobotHost::board_duties(std::size_t i, double max_wheel_speed_mps) const {
  const drivers::WheelCalibration uncalibrated{};
  const auto& w = robots_[i].last.output.wheels;
  const bool finite = std::isfinite(w.left_mps) && std::isfinite(w.right_mps);
  const auto sent = drivers::sim_board_wheels(finite ? w.left_mps : 0.0, finite ? w.right_mps : 0.0,
                                              max_wheel_speed_mps, uncalibrated, uncalibrated);
  return {sent.left_duty, sent.right_duty};
}

RobotHost::RobotHost(const Scenario& sc, const model::ControlConfig& control) : bus_delay_s_(sc.timing.bus_delay_s) {
  // The robots' own lines (each one's start engage, formation role, release: 300 at 100 robots) only when
  // swarm-sim logs at debug; their faults are in the run's metrics.
  const auto& main_log = spdlog::default_logger();
  auto robots_log = std::make_shared<spdlog::logger>("robots", main_log->sinks().begin(), main_log->sinks().end());
  robots_log->set_level(main_log->level() <= spdlog::level::debug ? main_log->level() : spdlog::level::err);
  const std::size_t n = sc.robots.size();
  const double period = 1.0 / control.rate_hz;
  robots_.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    fw::RobotAppConfig c;
    c.id = sc.robots[i].id;
    c.control = control;
    c.clock = fw::ClockSync::Mode::shared;  // the simulated camera and robots share one clock
    c.firmware_version = "swarm-sim";
    c.logger = robots_log;
    c.start_engage = (bus::EngageId{0x50} << 56U) + static_cast<bus::EngageId>(c.id);  // deterministic, non-zero
    start_engages_.push_back(c.start_engage);
    robots_.emplace_back(std::move(c), period, period * static_cast<double>(i) / static_cast<double>(n));
  }
}

bus::EstopCmd RobotHost::resume_all() const {
  bus::EstopCmd resume;
  resume.seq = 1;
  resume.releases = start_engages_;
  return resume;
}

bool RobotHost::deliver_to_all(const bus::Message& message, double now_s) {
  const auto decoded = through_codec(message);
  if (!decoded) return false;
  for (auto& r : robots_) r.app.on_message(*decoded, now_s);
  return true;
}

bool RobotHost::deliver_poses(const bus::Poses& frame, double now_s) {
  const bus::Buffer wire = bus::encode(frame);
  bool all = true;
  for (auto& r : robots_) {  // each robot reads the entries it needs: one may refuse what another takes
    auto read = r.poses.assign({wire.data(), wire.size()});
    if (read) read = r.app.on_poses(r.poses, now_s);
    if (!read) {
      all = false;
      continue;
    }
    r.new_pose = true;
    (void)r.interest.update(r.app.state_ids_used(), frame.robots.size(), now_s);
  }
  return all;
}

void RobotHost::deliver_states(double now_s) {
  while (!states_in_flight_.empty() && states_in_flight_.front().deliver_s <= now_s + 1e-12) {
    const bus::Message& m = states_in_flight_.front().state;
    const int id = std::get<bus::RobotState>(m).id;
    for (auto& r : robots_)
      if (r.interest.wants(id)) r.app.on_message(m, now_s);
    states_in_flight_.pop_front();
  }
}

void RobotHost::publish(const bus::RobotState& state, double now_s) {
  if (auto decoded = through_codec(state)) states_in_flight_.push_back({now_s + bus_delay_s_, std::move(*decoded)});
}

const std::vector<std::size_t>& RobotHost::step(double now_s) {
  deliver_states(now_s);
  stepped_.clear();
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    Robot& r = robots_[i];
    if (!r.schedule.due(now_s, r.new_pose)) continue;
    r.last = r.app.step(now_s);
    r.schedule.stepped(now_s, r.new_pose);
    r.new_pose = false;
    if (r.last.publish_state) publish(r.last.state, now_s);
    stepped_.push_back(i);
  }
  return stepped_;
}

}  // namespace jetswarm::sim

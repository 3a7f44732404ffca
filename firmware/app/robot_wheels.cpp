#include "jetswarm/fw/robot_wheels.hpp"

#include <algorithm>
#include <cmath>

#include "jetswarm/time.hpp"

namespace jetswarm::fw {

jetswarm::Result<std::unique_ptr<RobotWheels>> RobotWheels::open(const RunConfig& config, HardwareOptions options,
                                                                 zmq::context_t& context) {
  std::unique_ptr<RobotWheels> w(new RobotWheels(config));
  if (config.board.kind == BoardKind::sim) {
    bus::SocketOptions socket_options;
    socket_options.curve = config.curve;
    w->sim_pub_ = std::make_unique<bus::Publisher>(
        context, config.wheels_endpoint.empty() ? config.frontend : config.wheels_endpoint, socket_options);
    return w;
  }
  auto hardware = MotorHardware::open(config.board, std::move(options));
  if (!hardware) return hardware.error();
  w->hardware_ = std::move(hardware).value();
  return w;
}

jetswarm::Result<> RobotWheels::set_wheel_speeds(double left_mps, double right_mps) {
  if (hardware_) return hardware_->drive().set_wheel_speeds(left_mps, right_mps);
  const auto s = drivers::sim_board_wheels(left_mps, right_mps, sim_max_mps_, board_.left, board_.right);
  publish(s.left_mps, s.right_mps, s.left_duty, s.right_duty);
  return {};
}

jetswarm::Result<> RobotWheels::set_duties(double left_duty, double right_duty) {
  if (hardware_) return hardware_->board().set_wheels(left_duty, right_duty);
  auto mps = [](double duty, const drivers::WheelCalibration& c) {
    const double above = std::max(0.0, std::abs(duty) - c.dead_band_duty);
    return std::clamp(std::copysign(c.gain_mps_per_duty * above, duty), -bus::kMaxSpeed_mps, bus::kMaxSpeed_mps);
  };
  publish(mps(left_duty, board_.left), mps(right_duty, board_.right), left_duty, right_duty);
  return {};
}

jetswarm::Result<> RobotWheels::stop() { return hardware_ ? hardware_->stop() : set_wheel_speeds(0.0, 0.0); }

double RobotWheels::max_wheel_speed_mps() const {
  return hardware_ ? hardware_->drive().max_wheel_speed_mps() : sim_max_mps_;
}

void RobotWheels::publish(double left_mps, double right_mps, double left_duty, double right_duty) {
  const bus::Wheels w{static_cast<std::uint16_t>(id_), monotonic_s(), left_mps, right_mps, left_duty, right_duty};
  (void)sim_pub_->publish(w);  // at the high-water mark ZeroMQ drops it; the next cycle sends a newer one
}

}  // namespace jetswarm::fw

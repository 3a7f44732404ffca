// The robots of `swarm-sim run`: each one swarm-fw's own robot host (fw::RobotApp, stepped by
// fw::StepSchedule, taking the states fw::StateInterest asks for), fed in simulated time the messages its
// bus would bring: the camera's poses (encoded once, read in place as swarm-fw reads them), the obstacles,
// the states of the robots it uses (encoded and decoded once, delivered a bus delay after they were
// published) and the operator's commands (through the codec, as the broker would forward them). In-process
// and in order: deterministic for a seed.
#pragma once

#include <cstdint>
#include <deque>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/fw/state_interest.hpp"
#include "jetswarm/fw/step_schedule.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

class RobotHost {
 public:
  /// What a robot on the sim board runs: the scenario's control keys, its drive's exact-zero stop (every robot is
  /// uncalibrated on the sim board, as the robot configs `swarm-sim world` writes). `swarm-sim run` and lockstep.
  static model::ControlConfig sim_board_control(const Scenario& sc);
  struct Duties {
    double left = 0.0;
    double right = 0.0;
  };
  /// Robot i's last wheel command as its sim board sends it to the world's motor model (uncalibrated duties of
  /// at most max_wheel_speed_mps); a non-finite command as a stop, as swarm-fw's loop sends it (run.cpp).
  Duties board_duties(std::size_t i, double max_wheel_speed_mps) const;

  /// Every robot of the scenario with its control configuration `control` (swarm-fw's config), its loop
  /// phase spread over one period (robots are not synchronised), e-stopped by its start engage.
  RobotHost(const Scenario& sc, const model::ControlConfig& control);

  std::size_t size() const { return robots_.size(); }
  /// An operator's message to every robot, as the broker fans it out: encoded and decoded (a message the
  /// robots' decoder refuses is refused here too: false, and delivered to none).
  bool deliver_to_all(const bus::Message& message, double now_s);
  /// The resume an operator sends after seeing every robot's state: it names every robot's start engage.
  bus::EstopCmd resume_all() const;
  /// A camera frame arriving now, read by each robot as swarm-fw reads it; false when some robot refused
  /// it (an entry it needs malformed: that robot takes nothing of it, as on swarm-fw).
  bool deliver_poses(const bus::Poses& frame, double now_s);
  /// Delivers the states due by now, then steps the robots whose loop steps now (a new pose, or the
  /// tick) and publishes their states. Returns the robots stepped, in index order.
  const std::vector<std::size_t>& step(double now_s);

  const fw::RobotApp& app(std::size_t i) const { return robots_[i].app; }
  /// Robot i's last step (zero wheels and no state before its first).
  const fw::RobotApp::Step& last(std::size_t i) const { return robots_[i].last; }

 private:
  struct Robot {
    explicit Robot(fw::RobotAppConfig config, double period_s, double phase_s)
        : app(std::move(config)), schedule(period_s, phase_s) {}
    fw::RobotApp app;
    fw::StepSchedule schedule;
    fw::StateInterest interest;
    bus::PosesView poses;
    bool new_pose = false;
    fw::RobotApp::Step last;
  };
  struct StateInFlight {
    double deliver_s;
    bus::Message state;  // decoded once for every robot that takes it
  };
  void deliver_states(double now_s);
  void publish(const bus::RobotState& state, double now_s);

  std::vector<Robot> robots_;
  std::vector<bus::EngageId> start_engages_;
  double bus_delay_s_;
  std::deque<StateInFlight> states_in_flight_;  // publish order (one delay for all)
  std::vector<std::size_t> stepped_;
};

}  // namespace jetswarm::sim

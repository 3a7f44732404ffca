// The project's deterministic simulator stepped by its client (issue 36): a user's script advances simulated
// time one control period at a time, with the same robot code as swarm-sim run (RobotHost: each robot
// swarm-fw's RobotApp, safety filter included) and the scenario's camera and wheel error models. The messages
// go in and come out as the broker would carry them; `swarm-sim lockstep` serves it over ZeroMQ (lockstep_server).
#pragma once

#include <optional>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/sim/floor.hpp"
#include "jetswarm/sim/robot_host.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

class Lockstep {
 public:
  /// The scenario's robots, camera, wheels and obstacles (its groups' formations and tasks are not sent: the
  /// client commands). At time 0 the robots have the obstacles and are released, as an operator's resume does.
  explicit Lockstep(const Scenario& scenario);

  struct Published {
    double time_s = 0.0;                  // simulated time after the advance
    std::optional<bus::Poses> poses;      // the newest camera frame delivered in the advance
    std::vector<bus::RobotState> states;  // each robot's newest state published in it (robots that published)
    bus::Poses truth;                     // every robot's true pose at time_s
  };
  /// Delivers `messages` to every robot now (each through the codec, as the broker forwards it: false in
  /// `refused` for one the robots' decoder refuses), then advances by duration_s (> 0, at most 60 s).
  Published advance(const std::vector<bus::Message>& messages, double duration_s, std::vector<bool>* refused = nullptr);
  double time_s() const { return time_s_; }
  std::size_t robots() const { return robots_.size(); }

 private:
  void physics_step(double t, Published& out);

  const Scenario scenario_;
  World world_;
  RobotHost robots_;
  double time_s_ = 0.0;
  long long step_ = 0;     // physics steps done: time is step_ / physics_rate_hz, never a sum of rounded periods
  double target_s_ = 0.0;  // the sum of the durations asked: each advance ends at the physics step nearest it
  std::vector<std::optional<bus::RobotState>> newest_;  // scratch: per robot, in the advance
};

}  // namespace jetswarm::sim

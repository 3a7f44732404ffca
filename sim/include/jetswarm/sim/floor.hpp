// The simulated floor and camera, shared by both simulators: `swarm-sim run` steps it in simulated
// time beside the robots' control steps, `swarm-sim world` runs it in real time behind the bus. It
// integrates the robots from their wheel commands (through each robot's motor model, wheel-gain
// errors and true wheel separation) and captures camera frames with rate, latency, jitter, noise and
// drops, capture-stamped and with the truth beside them.
#pragma once

#include <deque>
#include <random>
#include <string_view>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

/// The motor model: signed wheel speed for a signed duty (zero inside the dead band, capped at max_mps).
double motor_speed_mps(double duty, double gain, double dead_band_duty, double max_mps);

/// The simulator-only topic with the true poses (a `Poses` payload) at each capture.
inline constexpr std::string_view kTruthTopic = bus::kSimTruthTopic;

class World {
 public:
  /// `start_s`: the clock's time now (the world runs on the host's monotonic clock, like the robots).
  World(const Scenario& scenario, double start_s);

  /// A robot's wheel command (from wheels/<id>/), held until the next one.
  void set_wheels(int id, double left_mps, double right_mps, double now_s);
  /// A robot's duties (-1..1, from wheels/<id>/ since protocol 1.1), through the robot's motor model.
  void set_wheel_duties(int id, double left_duty, double right_duty, double now_s);
  /// Integrates every robot from the last call to now (exact arcs, piecewise constant wheels). A robot
  /// whose last command is older than wheel_timeout_s stops (at stamp + wheel_timeout_s), as a robot
  /// whose software died would if its board stopped the motors. Lazy: a robot's arc is integrated only
  /// when its command changes or its pose is read (truth(), a capture), in one exact arc per constant
  /// command instead of one per call (the same poses up to rounding; docs/PERFORMANCE.md).
  void advance_to(double now_s);

  struct Frame {
    double deliver_s;  // when the frame reaches the robots (capture + latency + jitter)
    bus::Poses measured;
    bus::Poses truth;
  };
  /// Camera frames captured up to now (at the camera rate) and due for delivery by now; dropped frames
  /// are counted and never delivered. A frame shows the truth as last advanced (advance_to(now) first)
  /// and is stamped with that time.
  std::vector<Frame> frames_due(double now_s);

  bus::Obstacles obstacles(double now_s) const;
  /// Every robot's true pose now (brings the lazily integrated arcs up to now).
  const std::vector<Pose2>& truth() const;
  /// The true twist of robot `index` (Scenario::robots order) from its last command, as advance_to
  /// integrates it: the motor model, the wheel gains, the true wheel separation.
  Twist twist(std::size_t index) const { return twist_at(index, now_s_); }
  std::uint64_t frames_dropped() const { return dropped_; }
  double wheel_timeout_s = 0.5;

 private:
  Twist twist_at(std::size_t index, double at_s) const;
  /// Robot `index`'s twist while its command is live (motor model, gains, separation), no timeout.
  Twist commanded_twist(std::size_t index) const;
  void set_command(int id, double left, double right, double now_s, bool duties);
  /// Integrates robot `index` from where it was left to now_s_ (its command is constant in between).
  void catch_up(std::size_t index) const;

  Scenario sc_;
  std::vector<std::size_t> index_of_id_;  // robot id -> index in Scenario::robots (kNoRobot: none)
  mutable std::vector<Pose2> truth_;      // robot i's pose at at_s_[i] (lazy: see advance_to)
  mutable std::vector<double> at_s_;
  struct WheelCmd {
    double left_mps = 0.0;
    double right_mps = 0.0;
    double stamp_s = -1e9;
    bool duties = false;  // left/right are duties for the motor model, not m/s
    Twist twist;          // what the command performs (commanded_twist), computed once per command
  };
  std::vector<WheelCmd> wheels_;
  double now_s_;
  double next_capture_s_;
  std::uint64_t frame_seq_ = 0;
  std::uint64_t dropped_ = 0;
  std::deque<Frame> in_flight_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> gauss_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

}  // namespace jetswarm::sim

// swarm-sim's world mode: the floor and the camera for real swarm-fw processes. It takes the wheel
// speeds robots publish (wheels/<id>/), integrates the robots with their wheel-gain errors, and
// publishes camera frames (`poses`, capture-stamped, with noise, latency, jitter and drops) and the
// obstacles exactly as swarm-vision would. It also publishes the ground truth on `sim/truth`.
#pragma once

#include <deque>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/sim/scenario.hpp"

namespace jetswarm::sim {

/// The motor model: signed wheel speed for a signed duty (zero inside the dead band, capped at max_mps).
double motor_speed_mps(double duty, double gain, double dead_band_duty, double max_mps);

/// The simulator-only topic with the true poses (a `Poses` payload) at each capture.
inline constexpr std::string_view kTruthTopic = "sim/truth";

class World {
 public:
  /// `start_s`: the clock's time now (the world runs on the host's monotonic clock, like the robots).
  World(const Scenario& scenario, double start_s);

  /// A robot's wheel command (from wheels/<id>/), held until the next one.
  void set_wheels(int id, double left_mps, double right_mps, double now_s);
  /// A robot's duties (-1..1, from wheels/<id>/ since protocol 1.1), through the robot's motor model.
  void set_wheel_duties(int id, double left_duty, double right_duty, double now_s);
  /// Integrates every robot from the last call to now (exact arcs, piecewise constant wheels). A robot
  /// whose last command is older than wheel_timeout_s stops, as a robot whose software died would
  /// if its board stopped the motors.
  void advance_to(double now_s);

  struct Frame {
    double deliver_s;  // when the frame reaches the robots (capture + latency + jitter)
    bus::Poses measured;
    bus::Poses truth;
  };
  /// Camera frames captured up to now (at the camera rate) and due for delivery by now; dropped frames
  /// are counted and never delivered.
  std::vector<Frame> frames_due(double now_s);

  bus::Obstacles obstacles(double now_s) const;
  const std::vector<Pose2>& truth() const { return truth_; }
  std::uint64_t frames_dropped() const { return dropped_; }
  double wheel_timeout_s = 0.5;

 private:
  Scenario sc_;
  std::vector<Pose2> truth_;
  struct WheelCmd {
    double left_mps = 0.0;
    double right_mps = 0.0;
    double stamp_s = -1e9;
    bool duties = false;  // left/right are duties for the motor model, not m/s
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

struct WorldOptions {
  std::string frontend = "tcp://127.0.0.1:5555";
  std::string backend = "tcp://127.0.0.1:5556";
  std::optional<double> duration_s;  // default: run until SIGINT/SIGTERM
  std::string robot_configs_dir;     // write one swarm-fw config per robot here (sim board), then run
  bool render = false;               // draw frames and detect the robots with the vision pipeline
};

/// Runs the world in real time on the bus until stopped. Returns an exit status.
int run_world(const Scenario& scenario, const WorldOptions& options);

/// A swarm-fw robot config (TOML) for one of the scenario's robots on the sim board.
std::string robot_config_toml(const Scenario& sc, int id, const std::string& frontend, const std::string& backend);

}  // namespace jetswarm::sim

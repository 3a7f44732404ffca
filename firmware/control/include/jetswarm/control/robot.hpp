// One robot's whole control step, as swarm-fw and swarm-sim run it: pose prediction through the
// camera latency, staleness checks, the leader or follower law, wheel mapping. Pure: time is an input.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <vector>

#include "jetswarm/control/formation.hpp"
#include "jetswarm/control/leader.hpp"
#include "jetswarm/control/right_of_way.hpp"
#include "jetswarm/control/safety.hpp"
#include "jetswarm/control/stall.hpp"
#include "jetswarm/control/turn_limit.hpp"
#include "jetswarm/control/wheels.hpp"

namespace jetswarm::control {

struct RobotParams {
  double half_separation_m = 0.06;  // r in V_L = v - w r
  double max_wheel_speed_mps = 0.5;
  double offset_d_m = 0.05;       // the follower's offset point P = p + d e(theta)
  double pose_timeout_s = 0.4;    // own pose older than this: stop (DESIGN 4)
  double leader_timeout_s = 0.4;  // a leader's pose or state older than this: stop
  double max_prediction_s = 0.2;  // predict through gaps up to this
  // A leader turns no faster than this share of the wheels' top speed over the distance of its farthest
  // follower's set point: the rotation alone must leave that follower room to drive and to correct.
  double formation_turn_share = 0.5;
  // ... and its go-to-goal gains shrink so that this heading error asks for that turn rate: camera noise
  // (0.5 deg) then asks for a small part of it, and the turn limit slows the leader only in real turns.
  double formation_full_turn_rad = 0.05;
  // The drive sends exact zero for a wheel asked less than this (drivers::WheelCalibration::stop_below_mps:
  // swarm-fw and swarm-sim copy their drive's here): the state publishes what the wheels then perform.
  double wheel_stop_below_mps = 0.005;
  // A leader turning at its formation's limit keeps a wheel at this multiple of that stop at least (it turns
  // on an arc, not in place, when the limit is slower than that: turn_limit.hpp).
  double turn_wheel_floor_factor = 2.0;
  StallParams stall;           // a leader with a task that makes no progress (detected, counted, recovered)
  SafetyParams safety;         // the filter every command passes last
  WheelBiasParams wheel_bias;  // the online estimate of the wheels' left/right difference
  YieldParams yield;           // a leader meeting another group (right_of_way.hpp)
};

/// How far an obstacle's edge may be from the robot and still change a step: the limit cycle's look-ahead
/// beyond its orbit (r_robot + delta + footprint_m, the formation's wider side, + the entry margin) or the
/// safety filter's range beyond its barrier (body + 2 d + margin), whichever reaches farther. Obstacles
/// farther away may be culled by the caller (only a merged cluster's far members are then left out).
double obstacle_reach_m(const LimitCycleParams& avoidance, const SafetyParams& safety, double footprint_m);

enum class Mode : std::uint8_t {
  Idle,
  Tracking,     // leader on a line / polyline reference
  GoingToGoal,  // leader, straight to the goal
  Avoiding,     // leader on a limit cycle
  GoalReached,
  Unreachable,        // leader stopped: goal inside an obstacle or a dead end
  Formation,          // follower
  FormationFallback,  // follower, l-l handed over to l-psi
  Stale,              // stopped: own pose or a leader's data too old
  Estop,
  External,         // applying a user's velocity command (through the safety filter)
  ExternalWaiting,  // external task, no command within its timeout: stopped
};
const char* to_string(Mode m);

/// The external task (docs/CONTROL.md, "A user's own controller"): a user's velocity commands, each applied
/// through the safety filter, the wheel limits and these acceleration limits.
struct ExternalParams {
  double command_timeout_s = 0.3;      // no command received for this long: stop
  double si_offset_m = 0.05;           // single integrator: the point this far ahead of the axle is moved
  double max_accel_mps2 = 1.0;         // |dv/dt| of the command applied (a stop is never slowed by it)
  double max_ang_accel_radps2 = 10.0;  // |dw/dt|
};

/// The newest velocity command for this robot, stamped with its arrival on the robot's clock.
struct ExternalCommand {
  bool single_integrator = false;  // (a, b) = (vx, vy) world frame of the offset point; else (v, w)
  double a = 0.0;
  double b = 0.0;
  double received_s = 0.0;
};

/// The unicycle twist that moves the point `offset_m` ahead of the axle at world velocity (vx, vy): the near-
/// identity map Robotarium's si_to_uni_dyn uses (v = e . u, w = (e_perp . u) / offset).
Twist single_integrator_to_unicycle(const Pose2& pose, double vx, double vy, double offset_m);

/// A pose as measured by the camera, stamped at capture.
struct PoseStamped {
  Pose2 pose;
  double capture_time_s = 0.0;
};

/// What the robot knows of another robot: its camera pose and its last published state.
struct NeighbourInput {
  int id = 0;
  std::optional<PoseStamped> pose;
  Twist applied;  // from its state message
  std::optional<double> state_time_s;
  // Its group has the right of way over this robot's (has_right_of_way of the two groups' names, which the
  // host compares: its state names its group); false when either is in no group or both in one.
  bool right_of_way = false;
};

struct RobotInput {
  double time_s = 0.0;
  std::optional<PoseStamped> self;
  std::span<const NeighbourInput> neighbours;
  std::span<const Circle> obstacles;
  bool estop = false;
  std::optional<ExternalCommand> external;  // the external task's newest command (ignored outside it)
};

struct RobotOutput {
  WheelCommand wheels;  // wheels.applied is what the state message publishes
  Mode mode = Mode::Idle;
  double pose_age_s = 0.0;
  Pose2 estimate;                    // own pose predicted to time_s
  std::optional<Vec2> target_point;  // follower: where its offset point should be
  std::optional<int> reattached_to;  // follower: the robot it follows while its own leader is lost
  LeaderController::Output leader;   // leader details (reference, errors, avoidance)
  SafetyFilter::Output safety;       // what the safety filter did
  Twist nominal;                     // the law's command before the filter
  double wheel_bias_radpm = 0.0;     // the wheel-bias estimate the wheel command compensates
  bool turn_limited = false;         // leader: the law's turn was slowed for the formation (curvature kept)
  bool turn_on_arc = false;          // ... and, too slow for the drive in place, driven on an arc
  bool stalled = false;              // leader: its law should move it and the camera sees no progress
  int stalls = 0;                    // leader: stalls detected since start (each recovered by lifting the limit)
  std::optional<int> yielding_to;    // leader: slowed (or held) for this robot of a group with the right of way
};

class RobotController {
 public:
  RobotController(int id, RobotParams robot, LeaderParams leader, FormationGains gains);

  int id() const { return id_; }
  /// Leader task (used when this robot is the formation's leader, or when there is no formation).
  void set_leader_task(LeaderTask task, double start_time_s);
  /// The external task (a user's own controller) on, with its limits, or off (nullopt): while on, the robot
  /// applies RobotInput::external whatever its formation role, and stops when none came within the timeout.
  void set_external(std::optional<ExternalParams> external);
  bool external() const { return external_.has_value(); }
  /// This robot's place in the formation: leader, follower, or not in it (idle). A formation change
  /// switches the role without a restart.
  void set_formation(const Formation& formation);
  bool is_leader() const { return is_leader_; }
  /// Its leader task's reference at time_s (LeaderController::tracked_reference).
  std::optional<Reference> leader_reference_at(double time_s) const { return leader_.tracked_reference(time_s); }
  /// New formation gains (operator tuning); the follower's law restarts with them.
  void set_gains(const FormationGains& gains) {
    gains_ = gains;
    set_formation(Formation(formation_));
  }
  bool is_follower() const { return follower_.has_value(); }
  /// Leader: the fastest turn its formation allows (infinite without followers turning with it).
  double max_turn_radps() const { return max_turn_radps_; }
  const WheelBiasEstimator& wheel_bias() const { return bias_; }
  /// Leader: stalls detected since start (RobotOutput::stalls, also while a step is stopped).
  int leader_stalls() const { return stall_.count(); }

  RobotOutput step(const RobotInput& in);

 private:
  Pose2 predict_self(const PoseStamped& m, double now_s) const;
  std::pair<Mode, Twist> external_step(const RobotInput& in, const Pose2& self, double dt);
  void remember(double time_s, const Twist& applied);
  void learn_wheel_bias(const PoseStamped& m);

  int id_;
  RobotParams robot_;
  LeaderController leader_;
  GoalGains goal_gains_;  // as configured; a wide formation's leader runs scaled ones (set_formation)
  FormationGains gains_;
  bool is_leader_ = true;
  double max_turn_radps_ = std::numeric_limits<double>::infinity();
  bool fresh(const NeighbourInput& n, double now_s) const;
  Mode leader_mode(const LeaderController::Output& o) const;
  bool leader_should_move(Mode mode, const LeaderController::Output& o) const;
  double target_distance_m(const Pose2& self) const;

  YieldLimit yield_to_groups(const RobotInput& in, const Pose2& self, double speed_mps);

  Formation formation_;
  Footprint footprint_;  // the formation's, as its leader sweeps it (right of way)
  std::optional<FollowerController> follower_;
  std::optional<FollowerController> reattached_;  // while a leader is lost
  SafetyFilter safety_;
  WheelBiasEstimator bias_;
  StallMonitor stall_;
  std::vector<Vec2> other_points_;       // scratch: neighbours' predicted offset points (capacity kept between steps)
  std::vector<CrossingRobot> crossing_;  // scratch: other groups' robots with the right of way
  struct Classified {
    bool across;  // it came across the path when first seen in range
    double seen_s;
  };
  std::map<int, Classified> comes_across_;  // ... in range, by id
  std::optional<double> last_step_s_;
  std::optional<ExternalParams> external_;
  Twist external_twist_;  // the last external command applied (acceleration limits count from it)
  // Performed twists of the last steps, for predicting the pose through the camera latency, with the
  // distance and yaw performed before each (since the controller started), for the wheel-bias estimate.
  struct Applied {
    double time_s;
    Twist twist;
    double travel_m;
    double yaw_rad;
  };
  std::array<Applied, 64> history_{};
  std::size_t history_len_ = 0;
  std::size_t history_head_ = 0;
};

}  // namespace jetswarm::control

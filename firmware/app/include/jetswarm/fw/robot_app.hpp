// The firmware's control core between the bus and the wheels: it keeps the newest poses, states,
// obstacles and commands, and at each step runs control::RobotController (the same code as swarm-sim)
// and builds the state message. No sockets, no clock, no I2C: the run loop passes time and messages in.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include "jetswarm/bus/clock_sync.hpp"
#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/bus/fusion.hpp"
#include "jetswarm/bus/id_table.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/control/robot.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/model/mode.hpp"

namespace jetswarm::fw {

/// The per-camera clock offset (bus/clock_sync.hpp: shared with the viewers).
using ClockSync = bus::ClockSync;

struct RobotAppConfig {
  int id = 1;
  model::ControlConfig control;  // every [control], [leader] and [safety] key
  ClockSync::Mode clock = ClockSync::Mode::shared;
  double pose_gate_sigma_m = 0.01;  // own-pose jumps beyond v_max dt + 3 sigma are rejected (twice)
  std::string firmware_version;
  bus::EngageId start_engage = 0;          // the engage that holds the robot at start; 0: a fresh random one
  std::shared_ptr<spdlog::logger> logger;  // where it logs; nullptr: the default logger (swarm-fw's)
};

/// Why a command was refused (kept in the state's last_error).
class RobotApp {
 public:
  explicit RobotApp(RobotAppConfig config);

  /// Takes in one decoded message that arrived at local time now_s.
  void on_message(const bus::Message& message, double now_s);
  /// Takes in this robot's entry of one cmd/velocity step (bus::find_velocity) that arrived at now_s: applied in
  /// the external task if newer than the last step of its source and not delayed beyond the command timeout
  /// (the sender's stamp on this clock by a ClockSync estimate); else dropped (velocity_steps_dropped()).
  void on_velocity(const bus::VelocityFor& step, double now_s);
  /// cmd/velocity steps dropped as repeated, reordered or delayed (not counting steps outside the external task).
  std::uint64_t velocity_steps_dropped() const { return velocity_dropped_; }
  /// Takes in one `poses` read in place, reading only the entries this robot uses (needs_pose()). An
  /// error, and nothing taken in, when one of those is malformed: the message is refused as
  /// decode<Poses> would refuse it. For the entries it uses, the same as on_message(decode<Poses>).
  /// Keeps the message (swapped with the one kept before: `poses` holds that one after), so a new
  /// formation reads its members' entries at once.
  Result<void, bus::DecodeError> on_poses(bus::PosesView& poses, double now_s);
  /// Within this distance (m) of the own pose a neighbour's pose may constrain a step before the next
  /// `poses` comes (control's may_constrain, with the own pose up to pose_timeout_s old and every robot
  /// at most at twice this robot's max_wheel_speed_mps); farther ones need not be read. A group's leader reads
  /// as far as it yields to other groups (yield_range_m).
  double needed_radius_m() const;

  struct Step {
    control::RobotOutput output;
    bus::RobotState state;
    bool publish_state = false;  // changed, or the minimum rate is due
  };
  /// One control step at local time now_s.
  Step step(double now_s);

  /// Loop health, reported in the state message.
  void record_cycle(double period_s, bool overrun);
  /// A fault operators should see in the state's last_error, by source ("i2c", "formation", "params"),
  /// until that source clears it (the I2C writes work again, a formation or params command applies).
  void set_error(const std::string& source, std::string message);
  void clear_error(const std::string& source);
  /// The faults not yet cleared, joined with "; " (empty: none).
  std::string last_error() const;
  void set_battery(std::optional<double> volts) { battery_v_ = volts; }

  bool estop() const { return estop_ || estop_word_due_; }
  /// The bus made a connection (a broker came back): stopped until the next cmd/estop word, which every
  /// broker replays to a new subscriber. Poses over the new connection can come before it (the broker
  /// forwards at once, replays on its next turn): measured, a robot drove 30 ms on a restarted broker's
  /// poses before the engage it serves.
  void on_bus_connected();
  /// The e-stop as merged so far: the engages in force (its own start engage until a resume names it).
  const bus::EstopLatch& estop_latch() const { return estop_latch_; }
  /// The robots poses named in the last forget_robot_s, sorted: a formation preset's members.
  std::vector<int> known_robots() const;
  int id() const { return config_.id; }
  const control::RobotController& controller() const { return controller_; }
  /// The group the last formation naming this robot made it a member of; nullopt: in no group.
  const std::optional<std::string>& group() const { return group_; }
  /// Own poses the jump gate refused (a jump beyond v dt + 3 sigma, twice in a row at most).
  std::uint64_t rejected_pose_jumps() const { return rejected_jumps_; }
  /// Other robots' poses it refused (at twice this robot's top speed).
  std::uint64_t rejected_neighbour_jumps() const { return rejected_neighbour_jumps_; }
  /// Poses refused by the clock check (a capture stamp far from its camera's recent offset), all cameras.
  std::uint64_t clock_outliers() const;
  /// Each camera's sightings refused because another camera saw the robot elsewhere (bus/fusion.hpp).
  const std::map<std::uint16_t, std::uint64_t>& camera_disagreements() const { return fusion_.disagreements(); }
  /// The robots whose states this one uses: its formation's and those whose poses it read last (their
  /// applied twists feed the law and the filter's prediction), sorted; empty until a poses is read
  /// (then every robot's may matter). The run loop subscribes to these robots' state/<id>/ only.
  std::vector<int> state_ids_used() const;
  /// The obstacles control uses now: every camera's list, culled to those within reach of this robot, merged.
  std::size_t obstacles_in_use() const { return obstacles_.size(); }
  /// How often the lists were culled: once per list taken in and per kObstacleRecull_m the robot moved.
  std::uint64_t obstacle_culls() const { return obstacle_culls_; }
  /// Culled around a position, the lists stay right until the robot has moved this far from it.
  static constexpr double kObstacleRecull_m = 0.5;
  /// How many entries the last on_poses read (checked and took in) of the message.
  std::size_t poses_read() const { return needed_.size(); }
  /// Capture time (this robot's clock) of the own pose control last used, if any.
  std::optional<double> own_capture_time_s() const {
    return self_ ? std::optional<double>(self_->capture_time_s) : std::nullopt;
  }

 private:
  void on_estop(const bus::EstopCmd& cmd);
  void take_obstacles(const bus::Obstacles& o, double now_s);
  bool obstacle_cull_due() const;
  void cull_obstacles();
  void take_pose(const bus::RobotPose& r, std::uint16_t camera, double capture, double now_s);
  void log_disagreement(int robot, std::uint16_t camera) const;
  bool jumped(const control::NeighbourInput& last, int& in_row, const control::PoseStamped& p);
  control::NeighbourInput& neighbour(std::uint16_t id);
  ClockSync& clock_for(std::uint16_t camera);
  bool needs_pose(int id, double x_m, double y_m, const std::optional<Vec2>& self_in_message) const;
  void forget_unseen(double now_s);
  void on_formation(const bus::FormationCmd& cmd, double now_s);
  void on_group_command(const std::string& group, const bus::Message& m, double now_s);
  void apply_group_command(const bus::Message& m, double now_s);
  void apply_formation(const bus::FormationCmd& cmd);
  bool in_group(const std::string& group) const;
  void leave_group();
  void apply_params(const bus::ParamsCmd& cmd, double now_s);
  void on_external(const bus::ExternalCmd& cmd, double now_s);
  void apply_external(const bus::ExternalCmd& cmd);
  void end_external(const char* why);
  void log_stall(const control::SafetyFilter::Output& safety);
  void log_leader_stall(const control::RobotOutput& out, double now_s);

  RobotAppConfig config_;
  std::shared_ptr<spdlog::logger> log_;
  control::RobotController controller_;
  // One clock offset per camera (several camera PCs: several clocks); the sightings of every camera fused into
  // one pose per robot (bus/fusion.hpp).
  std::map<std::uint16_t, ClockSync> clocks_;
  bus::PoseFusion fusion_;
  // Each camera's obstacle list as it came; obstacles_ is their merge, culled around culled_at_ (the own
  // position then) to what control can reach, redone when a list comes or the robot has moved on.
  std::map<std::uint16_t, std::vector<bus::Circle>> obstacle_lists_;
  std::vector<std::vector<bus::Circle>> near_lists_;  // cull_obstacles' scratch
  bool obstacles_changed_ = false;
  std::optional<Vec2> culled_at_;
  std::uint64_t obstacle_culls_ = 0;
  double footprint_m_ = 0.0;  // the formation's wider side (the leader's orbit grows by it)
  std::optional<double> obstacles_refused_logged_s_;
  std::uint64_t obstacles_refused_ = 0;
  // Per robot id (itself too), found in one step each: a `poses` entry read costs two lookups, not four
  // tree walks (docs/PERFORMANCE.md, 100 robots); the neighbours go to control as they lie, in id order.
  bus::IdTable<control::NeighbourInput> neighbours_;
  struct Seen {
    double last_seen_s = 0.0;  // local time a pose message last named it
    int jumps_in_row = 0;      // its poses refused in a row by the jump gate
  };
  bus::IdTable<Seen> seen_;  // the robots poses named in the last forget_robot_s
  std::vector<control::Circle> obstacles_;
  std::optional<control::PoseStamped> self_;
  std::uint64_t rejected_jumps_ = 0;
  std::uint64_t rejected_neighbour_jumps_ = 0;
  // Engaged at start by an engage of its own (a fresh id, in its state): only a resume that names it, which
  // an operator can send only after seeing this robot's state, releases it; and every cmd/estop word from
  // any broker is merged (docs/PROTOCOL.md 4b), so no replay, copy or release of another engage does.
  bus::EstopLatch estop_latch_;
  bool estop_ = true;
  bool estop_word_due_ = true;  // no cmd/estop word heard since the bus last connected (on_bus_connected)
  int stalls_logged_ = 0;       // the safety filter's deadlocks (and infeasible stalls) logged so far
  int infeasible_stalls_logged_ = 0;
  int leader_stalls_logged_ = 0;  // the leader's own stalls (control::StallMonitor) logged so far
  std::optional<double> leader_stall_logged_s_;
  bus::CommandSeqs echoed_;
  bool have_formation_ = false;
  double path_corner_radius_m_ = 0.0;  // cmd/path corners: the radius the formation this robot leads can follow
  bool have_task_ = false;
  bool have_params_ = false;
  // The external task (a user's own controller, docs/PROTOCOL.md 4c): the cmd/external in force, the last one
  // an e-stop or another task ended (its replay must not restart it), the newest step's entry and its source.
  std::optional<bus::ExternalCmd> external_;
  std::optional<std::pair<std::string, std::uint64_t>> external_ended_;  // (group, seq)
  std::optional<control::ExternalCommand> velocity_;
  std::uint64_t velocity_source_ = 0;
  std::uint64_t velocity_seq_ = 0;
  ClockSync velocity_clock_{ClockSync::Mode::estimate};
  std::uint64_t velocity_dropped_ = 0;
  struct GroupCommands {
    std::optional<bus::Message> task;    // the group's newest cmd/goal, cmd/path or cmd/external
    std::optional<bus::Message> params;  // its newest cmd/params
  };
  static constexpr std::size_t kMaxRememberedGroups = bus::kMaxGroups;
  std::map<std::string, GroupCommands> group_commands_;
  std::optional<std::string> group_;           // the group this robot is a member of; none: idle (echoed in its state)
  std::map<std::string, std::string> errors_;  // source -> message
  std::optional<double> battery_v_;
  std::vector<int> formation_ids_;  // sorted: the formation's leader, followers and their leaders (read always)
  std::vector<std::pair<std::size_t, bus::RobotPose>> needed_;  // on_poses' entries, checked (reused)
  bus::PosesView kept_poses_;                                   // the last poses on_poses took in
  double kept_capture_s_ = 0.0;                                 // its capture time on this robot's clock
  std::uint16_t kept_camera_ = 0;                               // and its camera
  double kept_arrival_s_ = 0.0;                                 // and when it arrived
  void read_formation_poses();  // the kept message's entries a new formation makes needed
  std::optional<double> last_publish_s_;
  std::optional<bus::RobotState> last_state_;
  double period_sum_s_ = 0.0;
  std::uint64_t periods_ = 0;
  double period_max_s_ = 0.0;
  std::uint64_t overruns_ = 0;
};

using model::to_bus;  // the state's mode (jetswarm::model, shared with the simulator's recordings)

}  // namespace jetswarm::fw

// Decoded messages (what control code sees) and their encode/decode to the FlatBuffers wire format
// (shared/bus/schema/jetswarm.fbs). Decoding verifies the buffer, the protocol's major version and
// every number's range, and returns an error naming the field instead of a message that is wrong.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "jetswarm/bus/topics.hpp"
#include "jetswarm/geometry.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::bus {

/// Protocol version written into every message (mirrors ProtocolMajor/ProtocolMinor in the schema).
inline constexpr std::uint16_t kProtocolMajor = 3;
inline constexpr std::uint16_t kProtocolMinor = 3;
/// The older major this reader still decodes (docs/PROTOCOL.md 5): 1.x commands read as the default group.
inline constexpr std::uint16_t kOldestReadableMajor = 1;

/// An engage's identity (3.0): random, never 0; the only thing a release can name (docs/PROTOCOL.md 4b).
using EngageId = std::uint64_t;
inline constexpr std::size_t kMaxEstopEngages = 16;    // engages one word holds in force
inline constexpr std::size_t kMaxEstopReleases = 128;  // engages one word releases
/// The engage a 2.x engage (which carries no id) is read as: the same for the same seq, never 0.
EngageId legacy_engage_id(std::uint64_t seq);

/// Bounds the decoder enforces (docs/PROTOCOL.md, "Validation"): a lab floor, a JetBot's speeds.
inline constexpr double kMaxCoordinate_m = 1000.0;
inline constexpr double kMaxSpeed_mps = 10.0;
inline constexpr double kMaxTurnRate_radps = 100.0;
inline constexpr std::size_t kMaxRobots = 4096;
inline constexpr std::size_t kMaxListLength = 65536;
inline constexpr std::size_t kMaxStringLength = 1024;
inline constexpr std::size_t kMaxGroupNameLength = 32;
/// Groups a robot keeps the task and params of, and the broker latches per group command topic
/// (docs/PROTOCOL.md 4a): a client inventing groups cannot grow either's memory beyond this.
inline constexpr std::size_t kMaxGroups = 64;
/// Camera ids are 0 .. kMaxCameras-1 (since 2.1): the broker latches one obstacle list per camera.
inline constexpr std::size_t kMaxCameras = 64;
/// Circles in one camera's obstacle list (docs/PROTOCOL.md 3). A camera's view of a lab floor holds tens of
/// obstacles; a valid list of 10 000 far-away circles slowed a leader to 2 steps a second. Every camera at
/// the bound is 16 384 circles, which a robot culls by distance once per list (docs/CONTROL.md).
inline constexpr std::size_t kMaxObstacles = 256;

/// Why `name` is not a group name (at most kMaxGroupNameLength of A-Z a-z 0-9 _ -; "" is the default
/// group), or nullopt when it is one.
std::optional<std::string> refuse_group_name(std::string_view name);

using Bytes = std::span<const std::uint8_t>;
using Buffer = std::vector<std::uint8_t>;

inline Bytes as_bytes(std::string_view s) { return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}; }

// ---- payloads -----------------------------------------------------------------------------------

struct RobotPose {
  std::uint16_t id = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;  // decoded into (-pi, pi]
  double quality = 0.0;      // 0..1
  bool lost = false;         // not seen in this frame; pose is the last known one
};

/// `poses`: every robot in one camera frame.
struct Poses {
  std::uint64_t frame_seq = 0;
  double capture_time_s = 0.0;  // publisher's monotonic clock
  std::vector<RobotPose> robots;
  std::uint16_t camera_id = 0;  // since 2.1: the camera that took the frame (0: the only one, and every 2.0 frame)
};

/// `pose/<id>/`.
struct SinglePose {
  std::uint64_t frame_seq = 0;
  double capture_time_s = 0.0;
  RobotPose pose;
  std::uint16_t camera_id = 0;  // since 2.1
};

struct Circle {
  double x_m = 0.0;
  double y_m = 0.0;
  double radius_m = 0.0;
};

/// `obstacles` (latched).
struct Obstacles {
  double stamp_s = 0.0;
  std::vector<Circle> circles;
  std::uint16_t camera_id = 0;  // since 2.1: whose complete list this is (the broker latches one per camera)
};

enum class Mode : std::uint8_t {
  idle,
  tracking,
  going_to_goal,
  avoiding,
  goal_reached,
  unreachable,
  formation,
  formation_fallback,
  stale,
  estop,
  external,          // 3.3: applying the newest cmd/velocity entry
  external_waiting,  // 3.3: external task, no entry within its timeout: stopped
};
std::string_view to_string(Mode mode);
/// The last mode value (modes are 0 .. kLastMode): tables over every mode size themselves by it.
inline constexpr Mode kLastMode = Mode::external_waiting;

/// Command sequence numbers a robot echoes: the last of each command it applied.
struct CommandSeqs {
  std::uint64_t formation = 0;
  std::uint64_t goal = 0;
  std::uint64_t path = 0;
  std::uint64_t params = 0;
  std::uint64_t estop = 0;
  std::uint64_t external = 0;  // since 3.3
};

/// `state/<id>/`.
struct RobotState {
  std::uint16_t id = 0;
  double stamp_s = 0.0;
  Mode mode = Mode::idle;
  Pose2 pose;             // estimate control used, world frame
  double v_mps = 0.0;     // applied (after saturation)
  double w_radps = 0.0;   // applied (after saturation)
  double left_mps = 0.0;  // applied wheel speeds
  double right_mps = 0.0;
  double pose_age_s = 0.0;          // >= 0; finite (send a large value, e.g. 1e9, before the first pose)
  std::optional<double> battery_v;  // nullopt: the board has no monitor
  std::string last_error;
  std::string firmware_version;
  double loop_period_mean_s = 0.0;
  double loop_period_max_s = 0.0;
  std::uint64_t loop_overruns = 0;
  std::uint32_t deadlock_recoveries = 0;  // since 1.1: the safety filter's deadlock recoveries since start
  CommandSeqs echoed;
  /// Since 2.0: the group the robot is a member of ("" = the default group); nullopt: in no group (idle).
  /// A 1.x state reads as the default group (1.x knew no other).
  std::optional<std::string> group = std::nullopt;
  /// Since 3.0: the engages that hold the robot e-stopped (empty: released); what a resume must name.
  std::vector<EngageId> estop_engages = {};
  /// Since 3.1: a leader whose law drives it and whose camera shows no progress (docs/CONTROL.md, "Stalls"),
  /// and its stalls since start (a 3.0 state reads as false, 0).
  bool stalled = false;
  std::uint32_t leader_stalls = 0;
  /// Since 3.3: the cmd/velocity step applied last (its seq; 0: none) and how long ago it arrived (this robot's
  /// clock; nullopt: none since the external task began). The cmd/external echo is echoed.external.
  std::uint64_t velocity_seq = 0;
  std::optional<double> command_age_s = std::nullopt;
};

/// `wheels/<id>/`.
struct Wheels {
  std::uint16_t id = 0;
  double stamp_s = 0.0;
  double left_mps = 0.0;
  double right_mps = 0.0;
  /// Since 1.1: the duties (-1..1) behind those speeds, both or neither; the sim world's motor model uses them.
  std::optional<double> left_duty = std::nullopt;  // initialised: Wheels{id, stamp, l, r} stays warning-free
  std::optional<double> right_duty = std::nullopt;
};

enum class FormationLaw : std::uint8_t { l_psi, l_l };
enum class BearingFrame : std::uint8_t { leader, world };

/// One follower's controller and set points (DESIGN.md 3.3).
struct FollowerSpec {
  std::uint16_t id = 0;
  FormationLaw law = FormationLaw::l_psi;
  std::vector<std::uint16_t> leaders;  // l-psi: 1; l-l: 2
  std::vector<double> l_m;             // same count as leaders, each > 0
  double psi_rad = 0.0;                // l-psi only
  BearingFrame frame = BearingFrame::leader;
  std::int8_t side = 1;  // l-l: sign of S, -1 or +1
};

/// `cmd/formation`: a preset (non-empty name, spacing_m > 0) or explicit followers, never both.
struct FormationCmd {
  std::uint64_t seq = 0;
  std::uint16_t leader_id = 0;
  std::string preset;
  double spacing_m = 0.0;
  std::vector<FollowerSpec> followers;
  std::string group = {};                   // since 2.0: the group it defines ("" = the default group)
  std::vector<std::uint16_t> members = {};  // since 2.0, preset only: robots besides the leader
};

/// The robots `cmd` makes members of its group: the leader, then the followers or the preset's members
/// (a named group's preset without members: the leader alone). Empty for a default-group preset without
/// members: every robot in poses, the 1.x meaning.
std::vector<std::uint16_t> group_members(const FormationCmd& cmd);

/// `cmd/goal`.
struct GoalCmd {
  std::uint64_t seq = 0;
  double x_m = 0.0;
  double y_m = 0.0;
  double speed_mps = 0.0;  // > 0
  std::string group = {};  // since 2.0 ("" = the default group)
};

struct Waypoint {
  double x_m = 0.0;
  double y_m = 0.0;
};

/// `cmd/path`: at least one waypoint.
struct PathCmd {
  std::uint64_t seq = 0;
  std::vector<Waypoint> waypoints;
  double speed_mps = 0.0;  // > 0
  std::string group = {};  // since 2.0 ("" = the default group)
  /// Since 3.2: the corners' radius (0: sharp); nullopt: the radius the leader's formation can follow.
  std::optional<double> corner_radius_m = std::nullopt;
};

struct Param {
  std::string key;
  double value = 0.0;
};

/// `cmd/params`.
struct ParamsCmd {
  std::uint64_t seq = 0;
  std::vector<Param> params;
  std::string group = {};  // since 2.0 ("" = the default group)
};

/// `cmd/estop` (3.0): the engages this word holds in force and those it releases. An operator's engage holds
/// one new id; a resume releases the ids it saw in force; a broker's latched word is its whole EstopLatch.
struct EstopCmd {
  std::uint64_t seq = 0;                // the sender's count, echoed by robots; never compared for order
  std::vector<EngageId> engages = {};   // non-zero, at most kMaxEstopEngages
  std::vector<EngageId> releases = {};  // non-zero, at most kMaxEstopReleases
  bool engaged() const { return !engages.empty(); }
};

/// Since 3.3, `cmd/external` (latched per group): the group's task becomes applying cmd/velocity
/// (docs/PROTOCOL.md 4c). At least one member; the bounds are the decoder's.
struct ExternalCmd {
  std::uint64_t seq = 0;
  std::string group;
  std::vector<std::uint16_t> members;
  double command_timeout_s = 0.3;  // [kMinCommandTimeout_s, kMaxCommandTimeout_s]
  double si_offset_m = 0.05;       // [0.01, 0.5]
};
inline constexpr double kMinCommandTimeout_s = 0.05;
inline constexpr double kMaxCommandTimeout_s = 1.0;
inline constexpr double kMinSiOffset_m = 0.01;
inline constexpr double kMaxSiOffset_m = 0.5;

enum class VelocityKind : std::uint8_t { unicycle, single_integrator };

/// One robot's entry of a velocity step: unicycle (a = v m/s, b = w rad/s) or single integrator (a = vx, b = vy,
/// m/s in the world frame, of the point si_offset_m ahead of the axle).
struct VelocityEntry {
  std::uint16_t id = 0;
  double a = 0.0;
  double b = 0.0;
};

/// Since 3.3, `cmd/velocity` (never latched): one step of a user's controller (docs/PROTOCOL.md 4c).
struct VelocityCmd {
  std::uint64_t source = 0;  // the sender's random id, non-zero
  std::uint64_t seq = 0;     // +1 per step of the source
  double stamp_s = 0.0;      // the sender's monotonic clock
  VelocityKind kind = VelocityKind::unicycle;
  std::vector<VelocityEntry> entries;  // ids unique
};

/// One robot's entry of a `cmd/velocity` payload, found in place (`find_velocity`).
struct VelocityFor {
  std::uint64_t source = 0;
  std::uint64_t seq = 0;
  double stamp_s = 0.0;
  VelocityKind kind = VelocityKind::unicycle;
  std::optional<VelocityEntry> entry;  // nullopt: the step has none for this robot
};

struct TopicStats {
  std::string topic;
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  double messages_per_s = 0.0;
  double bytes_per_s = 0.0;
};

/// One subscriber connection in `stats/broker` (schema: SubscriberStats).
struct SubscriberStats {
  std::uint64_t connection = 0;
  std::string address;
  std::string name;  // "robot/<id>" for a robot's sockets
  std::uint32_t subscriptions = 0;
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  double messages_per_s = 0.0;
  double bytes_per_s = 0.0;
};

/// `stats/broker`.
struct BrokerStats {
  double stamp_s = 0.0;
  double uptime_s = 0.0;
  std::uint32_t subscribers = 0;
  std::uint32_t publishers = 0;
  std::vector<TopicStats> topics;
  std::string broker_id{};                          // 2.2: "<host> <backend endpoint>"; "" from a 2.1 broker (schema)
  std::vector<SubscriberStats> subscriber_stats{};  // 3.2; empty from an older broker
};

/// Any decoded payload; the alternative matches the topic's TopicKind.
using Message = std::variant<Poses, SinglePose, Obstacles, RobotState, Wheels, FormationCmd, GoalCmd, PathCmd,
                             ParamsCmd, EstopCmd, BrokerStats, ExternalCmd, VelocityCmd>;

/// The group a group command names (cmd/formation, goal, path, params, external); nullptr for any other message.
inline const std::string* command_group(const Message& m) {
  return std::visit(
      [](const auto& c) -> const std::string* {
        if constexpr (requires {
                        c.seq;
                        c.group;
                      })
          return &c.group;  // a command (a state's group is optional)
        return nullptr;
      },
      m);
}

// ---- errors -------------------------------------------------------------------------------------

/// Why a message was rejected. Each has its own counter (RejectionLog).
enum class RejectReason : std::uint8_t {
  unknown_topic,        // not a topic of docs/PROTOCOL.md
  bad_framing,          // not exactly [topic, payload]
  corrupt,              // FlatBuffers verifier failed: truncated, corrupt, or required field missing
  wrong_major_version,  // protocol.major_version differs from ours
  not_finite,           // NaN or infinity where a number is required
  out_of_range,         // a number, count, enum or string outside its documented bounds
  topic_mismatch,       // topic id differs from the payload's id (state/3/ carrying id 4)
};
inline constexpr std::size_t kRejectReasonCount = 7;
std::string_view to_string(RejectReason reason);

struct DecodeError {
  RejectReason reason = RejectReason::corrupt;
  std::string field;   // e.g. "robots[2].quality"; "" when the whole payload is at fault
  std::string detail;  // e.g. "1.5 not in [0, 1]"
  /// "out_of_range: robots[2].quality: 1.5 not in [0, 1]".
  std::string message() const;
};

template <class T>
using Decoded = Result<T, DecodeError>;

// ---- encode / decode ----------------------------------------------------------------------------

Buffer encode(const Poses& m);
Buffer encode(const SinglePose& m);
Buffer encode(const Obstacles& m);
Buffer encode(const RobotState& m);
Buffer encode(const Wheels& m);
Buffer encode(const FormationCmd& m);
Buffer encode(const GoalCmd& m);
Buffer encode(const PathCmd& m);
Buffer encode(const ParamsCmd& m);
Buffer encode(const EstopCmd& m);
Buffer encode(const BrokerStats& m);
Buffer encode(const ExternalCmd& m);
Buffer encode(const VelocityCmd& m);
/// Encodes whichever alternative `m` holds.
Buffer encode(const Message& m);

/// Decodes one payload type; T is one of Message's alternatives. Does not look at the topic.
template <class T>
Decoded<T> decode(Bytes payload);

/// Decodes a payload by its topic, and checks that a per-robot topic's id matches the payload's.
Decoded<Message> decode_message(std::string_view topic, Bytes payload);

/// One robot's entry of a `cmd/velocity` payload read in place (a robot's: docs/PROTOCOL.md 4c). Checks the whole
/// step's header (verifier, major version, source, stamp, count) and only `id`'s entry (its values, as
/// decode<VelocityCmd> checks them); entries of other robots are never read. Duplicate ids are refused by
/// decode<VelocityCmd>; this reader takes the first.
Decoded<VelocityFor> find_velocity(Bytes payload, std::uint16_t id);

/// A `poses` payload read in place, for a reader that needs a few of its entries (a robot: its own,
/// its formation's, its near neighbours'; docs/PROTOCOL.md 5, "Reading part of `poses`"). `assign`
/// runs, once for the whole message, what `decode<Poses>` checks of it: the verifier, the major
/// version, the stamp, the count and that no id repeats. `pose(i)` checks entry i's values exactly as
/// `decode<Poses>` does (same error), so an entry used is refused as before; entries never read are
/// never checked. Keeps its own aligned copy of the payload (reused from message to message).
class PosesView {
 public:
  PosesView() = default;
  PosesView(const PosesView&) = delete;
  PosesView& operator=(const PosesView&) = delete;
  PosesView(PosesView&&) = default;
  PosesView& operator=(PosesView&&) = default;

  /// Reads `payload`; on failure the view is empty (size() 0).
  Result<void, DecodeError> assign(Bytes payload);

  std::uint64_t frame_seq() const { return frame_seq_; }
  double capture_time_s() const { return capture_time_s_; }
  std::uint16_t camera_id() const { return camera_id_; }
  std::size_t size() const { return size_; }
  std::uint16_t id(std::size_t i) const;
  bool lost(std::size_t i) const;
  /// Entry i's x_m, y_m as sent, unchecked (NaN or out of range possible): to choose what to read.
  std::pair<double, double> raw_position(std::size_t i) const;
  /// Entry i, checked as `decode<Poses>` checks it.
  Decoded<RobotPose> pose(std::size_t i) const;
  /// Every entry, checked: what `decode<Poses>` returns for the same payload.
  Decoded<Poses> decode_all() const;

 private:
  const std::uint8_t* entry(std::size_t i) const { return entries_ + i * kEntrySize; }
  static constexpr std::size_t kEntrySize = 40;  // sizeof(wire::RobotPose); codec.cpp checks it
  std::vector<std::uint64_t> storage_;           // the payload, 8-byte aligned
  std::vector<std::uint64_t> seen_;              // one bit per id, for the duplicate check (all 0 between calls)
  const std::uint8_t* entries_ = nullptr;
  std::size_t size_ = 0;
  std::uint64_t frame_seq_ = 0;
  double capture_time_s_ = 0.0;
  std::uint16_t camera_id_ = 0;
};

/// The topic a message is published on (its id decides it for per-robot payloads).
std::string topic_of(const Message& m);

/// A command's `seq` (cmd/formation, goal, path, params, estop); nullptr for a message that has none.
inline std::uint64_t* command_seq(Message& m) {
  return std::visit(
      [](auto& c) -> std::uint64_t* {
        if constexpr (requires { c.seq; })
          return &c.seq;
        else
          return nullptr;
      },
      m);
}

}  // namespace jetswarm::bus

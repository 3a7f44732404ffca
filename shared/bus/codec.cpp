// Encode/decode between the structs control code uses and the FlatBuffers wire format. Decoding
// order: verifier (bounds, offsets, required fields), major version, then every value's range.
#include <flatbuffers/flatbuffers.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm_generated.h"

namespace jetswarm::bus {

namespace w = jetswarm::wire;

static_assert(kProtocolMajor == static_cast<std::uint16_t>(w::ProtocolMajor_Current), "schema and header disagree");
static_assert(kProtocolMinor == static_cast<std::uint16_t>(w::ProtocolMinor_Current), "schema and header disagree");
static_assert(static_cast<int>(w::Mode_MAX) == static_cast<int>(Mode::estop), "Mode enums disagree");
static_assert(kRejectReasonCount == static_cast<std::size_t>(RejectReason::topic_mismatch) + 1);

std::string_view to_string(Mode mode) {
  switch (mode) {
    case Mode::idle: return "idle";
    case Mode::tracking: return "tracking";
    case Mode::going_to_goal: return "going_to_goal";
    case Mode::avoiding: return "avoiding";
    case Mode::goal_reached: return "goal_reached";
    case Mode::unreachable: return "unreachable";
    case Mode::formation: return "formation";
    case Mode::formation_fallback: return "formation_fallback";
    case Mode::stale: return "stale";
    case Mode::estop: return "estop";
  }
  return "?";
}

std::string_view to_string(RejectReason reason) {
  switch (reason) {
    case RejectReason::unknown_topic: return "unknown_topic";
    case RejectReason::bad_framing: return "bad_framing";
    case RejectReason::corrupt: return "corrupt";
    case RejectReason::wrong_major_version: return "wrong_major_version";
    case RejectReason::not_finite: return "not_finite";
    case RejectReason::out_of_range: return "out_of_range";
    case RejectReason::topic_mismatch: return "topic_mismatch";
  }
  return "?";
}

std::optional<std::string> refuse_group_name(std::string_view name) {
  if (name.size() > kMaxGroupNameLength)
    return "group name of " + std::to_string(name.size()) + " bytes, at most " + std::to_string(kMaxGroupNameLength);
  for (const char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-'))
      return "group name '" + std::string(name) + "': only letters, digits, _ and - (\"\" is the default group)";
  return std::nullopt;
}

std::vector<std::uint16_t> group_members(const FormationCmd& cmd) {
  if (!cmd.preset.empty() && cmd.members.empty() && cmd.group.empty()) return {};  // 1.x: every robot in poses
  std::vector<std::uint16_t> ids{cmd.leader_id};
  for (const auto& f : cmd.followers) ids.push_back(f.id);
  for (const auto id : cmd.members) ids.push_back(id);
  return ids;
}

std::string DecodeError::message() const {
  std::string m(to_string(reason));
  if (!field.empty()) m += ": " + field;
  if (!detail.empty()) m += ": " + detail;
  return m;
}

namespace {

// ---- encoding -----------------------------------------------------------------------------------

const w::ProtocolVersion kVersion(kProtocolMajor, kProtocolMinor);

Buffer finish(flatbuffers::FlatBufferBuilder& fbb) {
  return Buffer(fbb.GetBufferPointer(), fbb.GetBufferPointer() + fbb.GetSize());
}

w::RobotPose to_wire(const RobotPose& p) { return w::RobotPose(p.x_m, p.y_m, p.heading_rad, p.quality, p.id, p.lost); }

// ---- validation ---------------------------------------------------------------------------------

// Internal only: thrown by the checks below and caught in decode(), so no exception leaves the codec.
struct Rejected {
  DecodeError error;
};

/// A field's path, built into a string only when a check fails.
struct Field {
  std::string_view name;
  std::string_view list = {};
  std::size_t index = 0;
  std::string_view outer = {};  // for nested lists: "followers[1].l_m[0]"
  std::size_t outer_index = 0;

  std::string str() const {
    std::string s;
    if (!outer.empty()) s += std::string(outer) + "[" + std::to_string(outer_index) + "].";
    if (!list.empty()) s += std::string(list) + "[" + std::to_string(index) + "]";
    if (!list.empty() && !name.empty()) s += ".";
    s += name;
    return s;
  }
};

[[noreturn]] void reject(RejectReason reason, const Field& f, std::string detail) {
  throw Rejected{DecodeError{reason, f.str(), std::move(detail)}};
}

std::uint16_t checked_camera(std::uint16_t id) {
  if (id >= kMaxCameras)
    reject(RejectReason::out_of_range, {"camera_id"},
           std::to_string(id) + " not in [0, " + std::to_string(kMaxCameras - 1) + "]");
  return id;
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

double finite(double v, const Field& f) {
  if (!std::isfinite(v)) reject(RejectReason::not_finite, f, num(v));
  return v;
}

[[noreturn, gnu::cold, gnu::noinline]] void reject_range(double v, double lo, double hi, const Field& f) {
  finite(v, f);
  reject(RejectReason::out_of_range, f, num(v) + " not in [" + num(lo) + ", " + num(hi) + "]");
}

// Inline with the check first: every entry of every `poses` a robot reads passes four (PERFORMANCE.md).
// A value within finite bounds is finite; anything else is refused as before (not finite, then out of range).
inline double in_range(double v, double lo, double hi, const Field& f) {
  if (v >= lo && v <= hi) [[likely]]
    return v;
  reject_range(v, lo, hi, f);
}

double positive(double v, double hi, const Field& f) {
  finite(v, f);
  if (!(v > 0.0) || v > hi) reject(RejectReason::out_of_range, f, num(v) + " not in (0, " + num(hi) + "]");
  return v;
}

double stamp(double v, const Field& f) { return in_range(v, 0.0, 1e12, f); }
double coordinate(double v, const Field& f) { return in_range(v, -kMaxCoordinate_m, kMaxCoordinate_m, f); }
// Headings may arrive unwrapped by at most one turn; decoding wraps them.
double heading(double v, const Field& f) { return wrap_angle(in_range(v, -2.0 * kPi, 2.0 * kPi, f)); }
double speed(double v, const Field& f) { return in_range(v, -kMaxSpeed_mps, kMaxSpeed_mps, f); }

template <class V>
std::size_t count(const V* v, std::size_t max, const Field& f) {
  const std::size_t n = v ? v->size() : 0;
  if (n > max) reject(RejectReason::out_of_range, f, std::to_string(n) + " elements, at most " + std::to_string(max));
  return n;
}

std::string text(const flatbuffers::String* s, const Field& f) {
  if (!s) return {};
  if (s->size() > kMaxStringLength)
    reject(RejectReason::out_of_range, f,
           std::to_string(s->size()) + " bytes, at most " + std::to_string(kMaxStringLength));
  return s->str();
}

template <class E>
E enum_value(int raw, int max, const Field& f) {
  if (raw < 0 || raw > max) reject(RejectReason::out_of_range, f, "unknown enum value " + std::to_string(raw));
  return static_cast<E>(raw);
}

template <class Table>
const Table* verified_root(Bytes payload, std::vector<std::uint64_t>& aligned) {
  if (payload.size() < 8)  // root offset + vtable offset: nothing shorter can be a table
    reject(RejectReason::corrupt, Field{""}, "payload of " + std::to_string(payload.size()) + " bytes is truncated");
  const std::uint8_t* data = payload.data();
  // FlatBuffers reads scalars in place; a ZeroMQ frame may sit at any address (small frames live
  // inside zmq_msg_t), so copy to 8-byte aligned storage when needed.
  if (reinterpret_cast<std::uintptr_t>(data) % alignof(std::uint64_t) != 0) {
    aligned.resize((payload.size() + 7) / 8);
    std::memcpy(aligned.data(), payload.data(), payload.size());
    data = reinterpret_cast<const std::uint8_t*>(aligned.data());
  }
  flatbuffers::Verifier verifier(data, payload.size(), /*max_depth=*/16, /*max_tables=*/100000);
  if (!verifier.VerifyBuffer<Table>(nullptr))
    reject(RejectReason::corrupt, Field{""},
           "flatbuffers verifier failed (truncated, corrupt or missing required field)");
  const Table* t = flatbuffers::GetRoot<Table>(data);
  const auto major = t->protocol()->major_version();
  if (major < kOldestReadableMajor || major > kProtocolMajor)
    reject(RejectReason::wrong_major_version, Field{"protocol.major_version"},
           std::to_string(major) + ", this reader speaks " + std::to_string(kOldestReadableMajor) + ".x to " +
               std::to_string(kProtocolMajor) + ".x");
  return t;
}

/// A group name field (absent = "", the default group); 1.x messages have none.
std::string group_name(const flatbuffers::String* s, const Field& f) {
  std::string g = text(s, f);
  if (auto why = refuse_group_name(g)) reject(RejectReason::out_of_range, f, *why);
  return g;
}

// The verifier checks a vector of structs for bounds but not for the structs' own alignment, so
// a crafted buffer can place 8-byte fields at 4-byte boundaries: copy each element out instead
// of reading it in place (found by fuzz_decode).
template <class S>
S element(const flatbuffers::Vector<const S*>* v, std::size_t i) {
  S s;
  std::memcpy(static_cast<void*>(&s), v->Data() + i * sizeof(S), sizeof(S));
  return s;
}

/// The same for a vector of doubles (fuzz_decode found an l_m vector at a 4-byte boundary).
double element(const flatbuffers::Vector<double>* v, std::size_t i) {
  double d;
  std::memcpy(&d, v->Data() + i * sizeof(double), sizeof d);
  return flatbuffers::EndianScalar(d);
}

/// A list of engage ids (3.0): each non-zero, at most `max`, read element by element (alignment, as above).
std::vector<EngageId> engage_ids(const flatbuffers::Vector<std::uint64_t>* v, std::size_t max, std::string_view name) {
  const std::size_t n = count(v, max, Field{name});
  std::vector<EngageId> ids(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t id;
    std::memcpy(&id, v->Data() + i * sizeof id, sizeof id);
    ids[i] = flatbuffers::EndianScalar(id);
    if (ids[i] == 0) reject(RejectReason::out_of_range, {"", name, i}, "engage id 0 (ids are non-zero)");
  }
  return ids;
}

[[gnu::always_inline]] inline RobotPose robot_pose(const w::RobotPose& p, std::string_view list, std::size_t i) {
  RobotPose r;
  r.id = p.id();
  r.x_m = coordinate(p.x_m(), {"x_m", list, i});
  r.y_m = coordinate(p.y_m(), {"y_m", list, i});
  r.heading_rad = heading(p.heading_rad(), {"heading_rad", list, i});
  r.quality = in_range(p.quality(), 0.0, 1.0, {"quality", list, i});
  r.lost = p.lost();
  return r;
}

// ---- per-type decoders --------------------------------------------------------------------------

template <class T>
struct Decoder;

template <>
struct Decoder<Poses> {
  static Poses run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::Poses>(b, tmp);
    Poses m;
    m.frame_seq = t->frame_seq();
    m.capture_time_s = stamp(t->capture_time_s(), {"capture_time_s"});
    m.camera_id = checked_camera(t->camera_id());
    const std::size_t n = count(t->robots(), kMaxRobots, {"robots"});
    m.robots.reserve(n);
    std::set<std::uint16_t> ids;
    for (std::size_t i = 0; i < n; ++i) {
      m.robots.push_back(robot_pose(element(t->robots(), i), "robots", i));
      if (!ids.insert(m.robots.back().id).second)
        reject(RejectReason::out_of_range, {"id", "robots", i}, "duplicate id " + std::to_string(m.robots.back().id));
    }
    return m;
  }
};

template <>
struct Decoder<SinglePose> {
  static SinglePose run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::SinglePose>(b, tmp);
    SinglePose m;
    m.frame_seq = t->frame_seq();
    m.capture_time_s = stamp(t->capture_time_s(), {"capture_time_s"});
    m.pose = robot_pose(*t->pose(), "", 0);
    m.camera_id = checked_camera(t->camera_id());
    return m;
  }
};

template <>
struct Decoder<Obstacles> {
  static Obstacles run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::Obstacles>(b, tmp);
    Obstacles m;
    m.stamp_s = stamp(t->stamp_s(), {"stamp_s"});
    m.camera_id = checked_camera(t->camera_id());
    const std::size_t n = count(t->circles(), kMaxObstacles, {"circles"});
    for (std::size_t i = 0; i < n; ++i) {
      const auto c = element(t->circles(), i);
      m.circles.push_back({coordinate(c.x_m(), {"x_m", "circles", i}), coordinate(c.y_m(), {"y_m", "circles", i}),
                           positive(c.radius_m(), kMaxCoordinate_m, {"radius_m", "circles", i})});
    }
    return m;
  }
};

template <>
struct Decoder<RobotState> {
  static RobotState run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::State>(b, tmp);
    RobotState m;
    m.id = t->id();
    m.stamp_s = stamp(t->stamp_s(), {"stamp_s"});
    m.mode = enum_value<Mode>(static_cast<int>(t->mode()), static_cast<int>(w::Mode_MAX), {"mode"});
    m.pose.x_m = coordinate(t->pose()->x_m(), {"pose.x_m"});
    m.pose.y_m = coordinate(t->pose()->y_m(), {"pose.y_m"});
    m.pose.heading_rad = heading(t->pose()->heading_rad(), {"pose.heading_rad"});
    m.v_mps = speed(t->v_mps(), {"v_mps"});
    m.w_radps = in_range(t->w_radps(), -kMaxTurnRate_radps, kMaxTurnRate_radps, {"w_radps"});
    m.left_mps = speed(t->left_mps(), {"left_mps"});
    m.right_mps = speed(t->right_mps(), {"right_mps"});
    m.pose_age_s = in_range(t->pose_age_s(), 0.0, 1e12, {"pose_age_s"});
    // NaN is the schema's "no battery monitor"; infinity is still an error.
    if (!std::isnan(t->battery_v())) m.battery_v = in_range(t->battery_v(), 0.0, 100.0, {"battery_v"});
    m.last_error = text(t->last_error(), {"last_error"});
    m.firmware_version = text(t->firmware_version(), {"firmware_version"});
    m.loop_period_mean_s = in_range(t->loop_period_mean_s(), 0.0, 1e6, {"loop_period_mean_s"});
    m.loop_period_max_s = in_range(t->loop_period_max_s(), 0.0, 1e6, {"loop_period_max_s"});
    m.loop_overruns = t->loop_overruns();
    m.echoed = {t->formation_seq(), t->goal_seq(), t->path_seq(), t->params_seq(), t->estop_seq()};
    m.deadlock_recoveries = t->deadlock_recoveries();
    // A 1.x robot knows only the default group.
    if (t->protocol()->major_version() < 2 || t->in_group()) m.group = group_name(t->group(), {"group"});
    m.estop_engages = engage_ids(t->estop_engages(), kMaxEstopEngages, "estop_engages");
    m.stalled = t->stalled();
    m.leader_stalls = t->leader_stalls();
    return m;
  }
};

template <>
struct Decoder<Wheels> {
  static Wheels run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::Wheels>(b, tmp);
    Wheels m{t->id(),
             stamp(t->stamp_s(), {"stamp_s"}),
             speed(t->left_mps(), {"left_mps"}),
             speed(t->right_mps(), {"right_mps"}),
             std::nullopt,
             std::nullopt};
    // NaN is "not sent" (older senders); a duty comes with its partner or not at all.
    const bool has_left = !std::isnan(t->left_duty());
    const bool has_right = !std::isnan(t->right_duty());
    if (has_left != has_right)
      reject(RejectReason::out_of_range, {has_left ? "right_duty" : "left_duty"},
             "left_duty and right_duty go together");
    if (has_left) {
      m.left_duty = in_range(t->left_duty(), -1.0, 1.0, {"left_duty"});
      m.right_duty = in_range(t->right_duty(), -1.0, 1.0, {"right_duty"});
    }
    return m;
  }
};

template <>
struct Decoder<FormationCmd> {
  static FormationCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::FormationCmd>(b, tmp);
    FormationCmd m;
    m.seq = t->seq();
    m.leader_id = t->leader_id();
    m.preset = text(t->preset(), {"preset"});
    const std::size_t n = count(t->followers(), kMaxRobots, {"followers"});
    if (m.preset.empty() == (n == 0))
      reject(RejectReason::out_of_range, {"preset"}, "give either a preset or followers, not both or neither");
    if (!m.preset.empty()) m.spacing_m = positive(t->spacing_m(), kMaxCoordinate_m, {"spacing_m"});
    m.group = group_name(t->group(), {"group"});
    const std::size_t nm = count(t->members(), kMaxRobots, {"members"});
    if (nm > 0 && m.preset.empty())
      reject(RejectReason::out_of_range, {"members"}, "members go with a preset; explicit followers are the members");
    std::set<std::uint16_t> seen{m.leader_id};
    for (std::size_t i = 0; i < nm; ++i) {
      const std::uint16_t id = t->members()->Get(static_cast<flatbuffers::uoffset_t>(i));
      if (!seen.insert(id).second)
        reject(RejectReason::out_of_range, {"", "members", i},
               "robot " + std::to_string(id) + " twice (or the leader)");
      m.members.push_back(id);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const auto* f = t->followers()->Get(static_cast<flatbuffers::uoffset_t>(i));
      FollowerSpec s;
      s.id = f->id();
      s.law = enum_value<FormationLaw>(static_cast<int>(f->law()), static_cast<int>(w::FormationLaw_MAX),
                                       {"law", "followers", i});
      const std::size_t want = s.law == FormationLaw::l_psi ? 1 : 2;
      const std::size_t nl = f->leaders() ? f->leaders()->size() : 0;
      const std::size_t nd = f->l_m() ? f->l_m()->size() : 0;
      if (nl != want)
        reject(RejectReason::out_of_range, {"leaders", "followers", i},
               std::to_string(nl) + " leaders, the law needs " + std::to_string(want));
      if (nd != want)
        reject(RejectReason::out_of_range, {"l_m", "followers", i},
               std::to_string(nd) + " separations, the law needs " + std::to_string(want));
      for (std::size_t k = 0; k < want; ++k) {
        s.leaders.push_back(f->leaders()->Get(static_cast<flatbuffers::uoffset_t>(k)));
        s.l_m.push_back(positive(element(f->l_m(), k), kMaxCoordinate_m, {"", "l_m", k, "followers", i}));
      }
      s.psi_rad = in_range(f->psi_rad(), -2.0 * kPi, 2.0 * kPi, {"psi_rad", "followers", i});
      s.frame = enum_value<BearingFrame>(static_cast<int>(f->frame()), static_cast<int>(w::BearingFrame_MAX),
                                         {"frame", "followers", i});
      if (f->side() != 1 && f->side() != -1)
        reject(RejectReason::out_of_range, {"side", "followers", i}, std::to_string(f->side()) + " is not -1 or +1");
      s.side = f->side();
      m.followers.push_back(std::move(s));
    }
    return m;
  }
};

template <>
struct Decoder<GoalCmd> {
  static GoalCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::GoalCmd>(b, tmp);
    return {t->seq(), coordinate(t->x_m(), {"x_m"}), coordinate(t->y_m(), {"y_m"}),
            positive(t->speed_mps(), kMaxSpeed_mps, {"speed_mps"}), group_name(t->group(), {"group"})};
  }
};

template <>
struct Decoder<PathCmd> {
  static PathCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::PathCmd>(b, tmp);
    PathCmd m;
    m.seq = t->seq();
    const std::size_t n = count(t->waypoints(), kMaxListLength, {"waypoints"});
    if (n == 0) reject(RejectReason::out_of_range, {"waypoints"}, "a path needs at least one waypoint");
    for (std::size_t i = 0; i < n; ++i) {
      const auto p = element(t->waypoints(), i);
      m.waypoints.push_back(
          {coordinate(p.x_m(), {"x_m", "waypoints", i}), coordinate(p.y_m(), {"y_m", "waypoints", i})});
    }
    m.speed_mps = positive(t->speed_mps(), kMaxSpeed_mps, {"speed_mps"});
    m.group = group_name(t->group(), {"group"});
    const double radius = in_range(t->corner_radius_m(), -1.0, kMaxCoordinate_m, {"corner_radius_m"});
    if (radius >= 0.0) m.corner_radius_m = radius;  // negative: the formation's (a 3.1 sender's default)
    return m;
  }
};

template <>
struct Decoder<ParamsCmd> {
  static ParamsCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::ParamsCmd>(b, tmp);
    ParamsCmd m;
    m.seq = t->seq();
    const std::size_t n = count(t->params(), kMaxListLength, {"params"});
    for (std::size_t i = 0; i < n; ++i) {
      const auto* p = t->params()->Get(static_cast<flatbuffers::uoffset_t>(i));
      Param q{text(p->key(), {"key", "params", i}), finite(p->value(), {"value", "params", i})};
      if (q.key.empty()) reject(RejectReason::out_of_range, {"key", "params", i}, "empty key");
      m.params.push_back(std::move(q));
    }
    m.group = group_name(t->group(), {"group"});
    return m;
  }
};

template <>
struct Decoder<EstopCmd> {
  static EstopCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::EstopCmd>(b, tmp);
    if (t->protocol()->major_version() < 3) return legacy(*t);
    EstopCmd m{t->seq(), engage_ids(t->engages(), kMaxEstopEngages, "engages"),
               engage_ids(t->releases(), kMaxEstopReleases, "releases")};
    if (t->engaged() != m.engaged())
      reject(RejectReason::out_of_range, {"engaged"},
             t->engaged() ? "true with no engage id" : "false with engage ids");
    return m;
  }
  /// A 2.x word names no engage: its engage is one engage of an id made from its seq (a repeat is the same
  /// engage); its release is refused, since it cannot say which engage it releases (docs/PROTOCOL.md 4b).
  static EstopCmd legacy(const w::EstopCmd& t) {
    if (!t.engaged())
      reject(RejectReason::out_of_range, {"engaged"},
             "a 2.x release names no engage and releases nothing: resume with a 3.0 tool");
    return {t.seq(), {legacy_engage_id(t.seq())}, {}};
  }
};

template <>
struct Decoder<BrokerStats> {
  static BrokerStats run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::BrokerStats>(b, tmp);
    BrokerStats m;
    m.stamp_s = stamp(t->stamp_s(), {"stamp_s"});
    m.uptime_s = stamp(t->uptime_s(), {"uptime_s"});
    m.subscribers = t->subscribers();
    m.publishers = t->publishers();
    const std::size_t n = count(t->topics(), kMaxListLength, {"topics"});
    for (std::size_t i = 0; i < n; ++i) {
      const auto* s = t->topics()->Get(static_cast<flatbuffers::uoffset_t>(i));
      m.topics.push_back({text(s->topic(), {"topic", "topics", i}), s->messages(), s->bytes(),
                          in_range(s->messages_per_s(), 0.0, 1e12, {"messages_per_s", "topics", i}),
                          in_range(s->bytes_per_s(), 0.0, 1e15, {"bytes_per_s", "topics", i})});
    }
    m.broker_id = text(t->broker_id(), {"broker_id"});
    const std::size_t k = count(t->subscriber_stats(), kMaxListLength, {"subscriber_stats"});
    for (std::size_t i = 0; i < k; ++i) {
      const auto* s = t->subscriber_stats()->Get(static_cast<flatbuffers::uoffset_t>(i));
      m.subscriber_stats.push_back({s->connection(), text(s->address(), {"address", "subscriber_stats", i}),
                                    text(s->name(), {"name", "subscriber_stats", i}), s->subscriptions(), s->messages(),
                                    s->bytes(),
                                    in_range(s->messages_per_s(), 0.0, 1e12, {"messages_per_s", "subscriber_stats", i}),
                                    in_range(s->bytes_per_s(), 0.0, 1e15, {"bytes_per_s", "subscriber_stats", i})});
    }
    return m;
  }
};

template <class T>
Decoded<Message> as_message(Bytes payload) {
  auto d = decode<T>(payload);
  if (!d) return Decoded<Message>::failure(d.error());
  return Message(std::move(d).value());
}

Decoded<Message> mismatch(std::uint16_t topic_id, std::uint16_t payload_id) {
  return Decoded<Message>::failure(
      {RejectReason::topic_mismatch, "id",
       "payload id " + std::to_string(payload_id) + " on the topic of robot " + std::to_string(topic_id)});
}

}  // namespace

template <class T>
Decoded<T> decode(Bytes payload) {
  std::vector<std::uint64_t> aligned;
  try {
    return Decoder<T>::run(payload, aligned);
  } catch (const Rejected& r) {
    return Decoded<T>::failure(r.error);
  }
}

// ---- poses read in place ------------------------------------------------------------------------

static_assert(sizeof(w::RobotPose) == 40, "PosesView::kEntrySize is sizeof(wire::RobotPose)");

Result<void, DecodeError> PosesView::assign(Bytes payload) {
  size_ = 0;
  entries_ = nullptr;
  try {
    // verified_root copies into `storage_` only when misaligned; copy always, so the view owns its bytes.
    storage_.resize((payload.size() + 7) / 8);
    if (!payload.empty()) std::memcpy(storage_.data(), payload.data(), payload.size());
    const Bytes own{reinterpret_cast<const std::uint8_t*>(storage_.data()), payload.size()};
    std::vector<std::uint64_t> unused;  // never filled: `own` is aligned
    const auto* t = verified_root<w::Poses>(own, unused);
    const double capture = stamp(t->capture_time_s(), {"capture_time_s"});
    const std::size_t n = count(t->robots(), kMaxRobots, {"robots"});
    const std::uint8_t* entries = n > 0 ? t->robots()->Data() : nullptr;
    // Ids are checked for repeats over the whole message (a bit per id; the bits set are cleared again).
    seen_.resize(65536 / 64);
    std::size_t dup = n;
    for (std::size_t i = 0; i < n && dup == n; ++i) {
      const std::uint16_t id = element(t->robots(), i).id();
      std::uint64_t& word = seen_[id / 64];
      const std::uint64_t bit = std::uint64_t{1} << (id % 64);
      if ((word & bit) != 0) dup = i;
      word |= bit;
    }
    for (std::size_t i = 0; i < std::min(dup + 1, n); ++i) seen_[element(t->robots(), i).id() / 64] = 0;
    if (dup < n)
      reject(RejectReason::out_of_range, {"id", "robots", dup},
             "duplicate id " + std::to_string(element(t->robots(), dup).id()));
    frame_seq_ = t->frame_seq();
    capture_time_s_ = capture;
    camera_id_ = checked_camera(t->camera_id());
    entries_ = entries;
    size_ = n;
    return {};
  } catch (const Rejected& r) {
    return r.error;
  }
}

namespace {
w::RobotPose wire_entry(const std::uint8_t* p) {
  w::RobotPose s;
  std::memcpy(static_cast<void*>(&s), p, sizeof s);  // the vector's structs may sit misaligned (see element())
  return s;
}
}  // namespace

std::uint16_t PosesView::id(std::size_t i) const { return wire_entry(entry(i)).id(); }

bool PosesView::lost(std::size_t i) const { return wire_entry(entry(i)).lost(); }

std::pair<double, double> PosesView::raw_position(std::size_t i) const {
  const auto s = wire_entry(entry(i));
  return {s.x_m(), s.y_m()};
}

Decoded<RobotPose> PosesView::pose(std::size_t i) const {
  try {
    return robot_pose(wire_entry(entry(i)), "robots", i);
  } catch (const Rejected& r) {
    return Decoded<RobotPose>::failure(r.error);
  }
}

Decoded<Poses> PosesView::decode_all() const {
  Poses m;
  m.frame_seq = frame_seq_;
  m.capture_time_s = capture_time_s_;
  m.camera_id = camera_id_;
  m.robots.reserve(size_);
  for (std::size_t i = 0; i < size_; ++i) {
    auto p = pose(i);
    if (!p) return Decoded<Poses>::failure(p.error());
    m.robots.push_back(*p);
  }
  return m;
}

template Decoded<Poses> decode<Poses>(Bytes);
template Decoded<SinglePose> decode<SinglePose>(Bytes);
template Decoded<Obstacles> decode<Obstacles>(Bytes);
template Decoded<RobotState> decode<RobotState>(Bytes);
template Decoded<Wheels> decode<Wheels>(Bytes);
template Decoded<FormationCmd> decode<FormationCmd>(Bytes);
template Decoded<GoalCmd> decode<GoalCmd>(Bytes);
template Decoded<PathCmd> decode<PathCmd>(Bytes);
template Decoded<ParamsCmd> decode<ParamsCmd>(Bytes);
template Decoded<EstopCmd> decode<EstopCmd>(Bytes);
template Decoded<BrokerStats> decode<BrokerStats>(Bytes);

Decoded<Message> decode_message(std::string_view topic, Bytes payload) {
  const auto parsed = parse_topic(topic);
  if (!parsed) {
    std::string shown(topic.substr(0, 64));
    for (char& c : shown)
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
    return Decoded<Message>::failure({RejectReason::unknown_topic, "", "'" + shown + "'"});
  }
  switch (parsed->kind) {
    case TopicKind::poses: return as_message<Poses>(payload);
    case TopicKind::pose: {
      auto d = decode<SinglePose>(payload);
      if (!d) return Decoded<Message>::failure(d.error());
      if (d->pose.id != *parsed->id) return mismatch(*parsed->id, d->pose.id);
      return Message(std::move(d).value());
    }
    case TopicKind::obstacles: return as_message<Obstacles>(payload);
    case TopicKind::state: {
      auto d = decode<RobotState>(payload);
      if (!d) return Decoded<Message>::failure(d.error());
      if (d->id != *parsed->id) return mismatch(*parsed->id, d->id);
      return Message(std::move(d).value());
    }
    case TopicKind::wheels: {
      auto d = decode<Wheels>(payload);
      if (!d) return Decoded<Message>::failure(d.error());
      if (d->id != *parsed->id) return mismatch(*parsed->id, d->id);
      return Message(std::move(d).value());
    }
    case TopicKind::formation: return as_message<FormationCmd>(payload);
    case TopicKind::goal: return as_message<GoalCmd>(payload);
    case TopicKind::path: return as_message<PathCmd>(payload);
    case TopicKind::params: return as_message<ParamsCmd>(payload);
    case TopicKind::estop: return as_message<EstopCmd>(payload);
    case TopicKind::broker_stats: return as_message<BrokerStats>(payload);
  }
  return Decoded<Message>::failure({RejectReason::unknown_topic, "", "unhandled kind"});
}

// ---- encoders -----------------------------------------------------------------------------------

Buffer encode(const Poses& m) {
  flatbuffers::FlatBufferBuilder fbb(64 + 48 * m.robots.size());
  std::vector<w::RobotPose> robots;
  robots.reserve(m.robots.size());
  for (const auto& r : m.robots) robots.push_back(to_wire(r));
  const auto vec = fbb.CreateVectorOfStructs(robots);
  fbb.Finish(w::CreatePoses(fbb, &kVersion, m.frame_seq, m.capture_time_s, vec, m.camera_id));
  return finish(fbb);
}

Buffer encode(const SinglePose& m) {
  flatbuffers::FlatBufferBuilder fbb(128);
  const auto p = to_wire(m.pose);
  fbb.Finish(w::CreateSinglePose(fbb, &kVersion, m.frame_seq, m.capture_time_s, &p, m.camera_id));
  return finish(fbb);
}

Buffer encode(const Obstacles& m) {
  flatbuffers::FlatBufferBuilder fbb(64 + 24 * m.circles.size());
  std::vector<w::Circle> circles;
  for (const auto& c : m.circles) circles.emplace_back(c.x_m, c.y_m, c.radius_m);
  const auto vec = fbb.CreateVectorOfStructs(circles);
  fbb.Finish(w::CreateObstacles(fbb, &kVersion, m.stamp_s, vec, m.camera_id));
  return finish(fbb);
}

Buffer encode(const RobotState& m) {
  flatbuffers::FlatBufferBuilder fbb(256);
  const auto err = fbb.CreateString(m.last_error);
  const auto fw = fbb.CreateString(m.firmware_version);
  const w::Pose2 pose(m.pose.x_m, m.pose.y_m, m.pose.heading_rad);
  const auto group = m.group ? fbb.CreateString(*m.group) : flatbuffers::Offset<flatbuffers::String>();
  fbb.Finish(w::CreateState(
      fbb, &kVersion, m.id, m.stamp_s, static_cast<w::Mode>(m.mode), &pose, m.v_mps, m.w_radps, m.left_mps, m.right_mps,
      m.pose_age_s, m.battery_v.value_or(std::numeric_limits<double>::quiet_NaN()), err, fw, m.loop_period_mean_s,
      m.loop_period_max_s, m.loop_overruns, m.echoed.formation, m.echoed.goal, m.echoed.path, m.echoed.params,
      m.echoed.estop, m.deadlock_recoveries, group, m.group.has_value(),
      m.estop_engages.empty() ? flatbuffers::Offset<flatbuffers::Vector<std::uint64_t>>()
                              : fbb.CreateVector(m.estop_engages),
      m.stalled, m.leader_stalls));
  return finish(fbb);
}

Buffer encode(const Wheels& m) {
  flatbuffers::FlatBufferBuilder fbb(96);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  fbb.Finish(w::CreateWheels(fbb, &kVersion, m.id, m.stamp_s, m.left_mps, m.right_mps, m.left_duty.value_or(nan),
                             m.right_duty.value_or(nan)));
  return finish(fbb);
}

Buffer encode(const FormationCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(256);
  std::vector<flatbuffers::Offset<w::FollowerSpec>> followers;
  for (const auto& f : m.followers) {
    const auto leaders = fbb.CreateVector(f.leaders);
    const auto l = fbb.CreateVector(f.l_m);
    followers.push_back(w::CreateFollowerSpec(fbb, f.id, static_cast<w::FormationLaw>(f.law), leaders, l, f.psi_rad,
                                              static_cast<w::BearingFrame>(f.frame), f.side));
  }
  const auto preset = m.preset.empty() ? flatbuffers::Offset<flatbuffers::String>() : fbb.CreateString(m.preset);
  const auto vec = fbb.CreateVector(followers);
  const auto group = fbb.CreateString(m.group);
  const auto members =
      m.members.empty() ? flatbuffers::Offset<flatbuffers::Vector<std::uint16_t>>() : fbb.CreateVector(m.members);
  fbb.Finish(w::CreateFormationCmd(fbb, &kVersion, m.seq, m.leader_id, preset, m.spacing_m, vec, group, members));
  return finish(fbb);
}

Buffer encode(const GoalCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(96);
  const auto group = fbb.CreateString(m.group);
  fbb.Finish(w::CreateGoalCmd(fbb, &kVersion, m.seq, m.x_m, m.y_m, m.speed_mps, group));
  return finish(fbb);
}

Buffer encode(const PathCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(64 + 16 * m.waypoints.size());
  std::vector<w::Point2> pts;
  for (const auto& p : m.waypoints) pts.emplace_back(p.x_m, p.y_m);
  const auto vec = fbb.CreateVectorOfStructs(pts);
  const auto group = fbb.CreateString(m.group);
  fbb.Finish(w::CreatePathCmd(fbb, &kVersion, m.seq, vec, m.speed_mps, group, m.corner_radius_m.value_or(-1.0)));
  return finish(fbb);
}

Buffer encode(const ParamsCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(128);
  std::vector<flatbuffers::Offset<w::Param>> params;
  for (const auto& p : m.params) params.push_back(w::CreateParam(fbb, fbb.CreateString(p.key), p.value));
  const auto vec = fbb.CreateVector(params);
  const auto group = fbb.CreateString(m.group);
  fbb.Finish(w::CreateParamsCmd(fbb, &kVersion, m.seq, vec, group));
  return finish(fbb);
}

EngageId legacy_engage_id(std::uint64_t seq) {
  // splitmix64's finaliser: a 2.x seq (wall-clock ms) spread over 64 bits, | 1 so it is never 0.
  std::uint64_t z = seq + 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (z ^ (z >> 31)) | 1u;
}

Buffer encode(const EstopCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(96 + 8 * (m.engages.size() + m.releases.size()));
  // Written even when equal to the default, so a reader of an older schema without the default
  // still sees the value.
  fbb.ForceDefaults(true);
  const auto engages = fbb.CreateVector(m.engages);
  const auto releases = fbb.CreateVector(m.releases);
  fbb.Finish(w::CreateEstopCmd(fbb, &kVersion, m.seq, m.engaged(), engages, releases));
  return finish(fbb);
}

Buffer encode(const BrokerStats& m) {
  flatbuffers::FlatBufferBuilder fbb(128 + 64 * m.topics.size() + 96 * m.subscriber_stats.size());
  std::vector<flatbuffers::Offset<w::TopicStats>> topics;
  for (const auto& t : m.topics)
    topics.push_back(
        w::CreateTopicStats(fbb, fbb.CreateString(t.topic), t.messages, t.bytes, t.messages_per_s, t.bytes_per_s));
  const auto vec = fbb.CreateVector(topics);
  const auto id = fbb.CreateString(m.broker_id);
  std::vector<flatbuffers::Offset<w::SubscriberStats>> subs;
  for (const auto& s : m.subscriber_stats)
    subs.push_back(w::CreateSubscriberStats(fbb, s.connection, fbb.CreateString(s.address), fbb.CreateString(s.name),
                                            s.subscriptions, s.messages, s.bytes, s.messages_per_s, s.bytes_per_s));
  const auto subs_vec = fbb.CreateVector(subs);
  fbb.Finish(
      w::CreateBrokerStats(fbb, &kVersion, m.stamp_s, m.uptime_s, m.subscribers, m.publishers, vec, id, subs_vec));
  return finish(fbb);
}

Buffer encode(const Message& m) {
  return std::visit([](const auto& v) { return encode(v); }, m);
}

std::string topic_of(const Message& m) {
  struct Visitor {
    std::string operator()(const Poses&) const { return std::string(kPosesTopic); }
    std::string operator()(const SinglePose& p) const { return pose_topic(p.pose.id); }
    std::string operator()(const Obstacles&) const { return std::string(kObstaclesTopic); }
    std::string operator()(const RobotState& s) const { return state_topic(s.id); }
    std::string operator()(const Wheels& s) const { return wheels_topic(s.id); }
    std::string operator()(const FormationCmd&) const { return std::string(kFormationTopic); }
    std::string operator()(const GoalCmd&) const { return std::string(kGoalTopic); }
    std::string operator()(const PathCmd&) const { return std::string(kPathTopic); }
    std::string operator()(const ParamsCmd&) const { return std::string(kParamsTopic); }
    std::string operator()(const EstopCmd&) const { return std::string(kEstopTopic); }
    std::string operator()(const BrokerStats&) const { return std::string(kBrokerStatsTopic); }
  };
  return std::visit(Visitor{}, m);
}

}  // namespace jetswarm::bus

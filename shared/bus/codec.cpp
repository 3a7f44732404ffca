// Encode/decode between the structs control code uses and the FlatBuffers wire format. Decoding
// order: verifier (bounds, offsets, required fields), major version, then every value's range.
#include <set>

#include "codec_checks.hpp"

namespace jetswarm::bus {

using namespace codec;  // the checks (codec_checks.hpp) and the wire namespace `w`
static_assert(kProtocolMajor == static_cast<std::uint16_t>(w::ProtocolMajor_Current), "schema and header disagree");
static_assert(kProtocolMinor == static_cast<std::uint16_t>(w::ProtocolMinor_Current), "schema and header disagree");
static_assert(static_cast<int>(w::Mode_MAX) == static_cast<int>(kLastMode), "Mode enums disagree");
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
    case Mode::external: return "external";
    case Mode::external_waiting: return "external_waiting";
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

// Decoded in codec_external.cpp (their Decoder is defined there).
extern template Decoded<ExternalCmd> decode<ExternalCmd>(Bytes);
extern template Decoded<VelocityCmd> decode<VelocityCmd>(Bytes);

namespace codec {

// ---- per-type decoders --------------------------------------------------------------------------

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
    m.echoed = {t->formation_seq(), t->goal_seq(), t->path_seq(), t->params_seq(), t->estop_seq(), t->external_seq()};
    m.deadlock_recoveries = t->deadlock_recoveries();
    // A 1.x robot knows only the default group.
    if (t->protocol()->major_version() < 2 || t->in_group()) m.group = group_name(t->group(), {"group"});
    m.estop_engages = engage_ids(t->estop_engages(), kMaxEstopEngages, "estop_engages");
    m.stalled = t->stalled();
    m.leader_stalls = t->leader_stalls();
    m.velocity_seq = t->velocity_seq();
    if (!std::isnan(t->command_age_s())) m.command_age_s = in_range(t->command_age_s(), 0.0, 1e12, {"command_age_s"});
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
Decoded<Message> as_message(Bytes payload) {  // codec_external.cpp's types are instantiated there (see below)
  auto d = decode<T>(payload);
  if (!d) return Decoded<Message>::failure(d.error());
  return Message(std::move(d).value());
}

Decoded<Message> mismatch(std::uint16_t topic_id, std::uint16_t payload_id) {
  return Decoded<Message>::failure(
      {RejectReason::topic_mismatch, "id",
       "payload id " + std::to_string(payload_id) + " on the topic of robot " + std::to_string(topic_id)});
}

}  // namespace codec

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
    case TopicKind::external: return as_message<ExternalCmd>(payload);
    case TopicKind::velocity: return as_message<VelocityCmd>(payload);
  }
  return Decoded<Message>::failure({RejectReason::unknown_topic, "", "unhandled kind"});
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
    std::string operator()(const ExternalCmd&) const { return std::string(kExternalTopic); }
    std::string operator()(const VelocityCmd&) const { return std::string(kVelocityTopic); }
  };
  return std::visit(Visitor{}, m);
}

}  // namespace jetswarm::bus

// The encoders: each struct into its FlatBuffers table (shared/bus/schema/jetswarm.fbs), stamped with this
// protocol version. Encoding never checks: decoding does (codec.cpp).
#include "codec_checks.hpp"

namespace jetswarm::bus {

using namespace codec;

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
      m.stalled, m.leader_stalls, m.echoed.external, m.velocity_seq,
      m.command_age_s.value_or(std::numeric_limits<double>::quiet_NaN())));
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

}  // namespace jetswarm::bus

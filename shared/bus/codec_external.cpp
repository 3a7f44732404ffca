// The 3.3 messages of a user's own controller (docs/PROTOCOL.md 4c): cmd/external, which puts a group under it, and
// cmd/velocity, its steps, which a robot reads in place for its own entry.
#include <set>

#include "codec_checks.hpp"

namespace jetswarm::bus {

using namespace codec;

namespace codec {

namespace {

VelocityKind velocity_kind(w::VelocityKind raw) {
  return enum_value<VelocityKind>(static_cast<int>(raw), static_cast<int>(w::VelocityKind_MAX), {"kind"});
}

std::uint64_t source_id(std::uint64_t source) {
  if (source == 0) reject(RejectReason::out_of_range, {"source"}, "source 0 (a sender's id is non-zero)");
  return source;
}

// Bounded like a twist the state carries: a unicycle's (v, w) or a point's world velocity (both speeds).
VelocityEntry velocity_entry(const w::VelocityEntry& e, VelocityKind kind, std::size_t i) {
  const double a = e.a();
  const double b = e.b();
  if (kind == VelocityKind::unicycle)
    return {e.id(), in_range(a, -kMaxSpeed_mps, kMaxSpeed_mps, {"a", "entries", i}),
            in_range(b, -kMaxTurnRate_radps, kMaxTurnRate_radps, {"b", "entries", i})};
  return {e.id(), in_range(a, -kMaxSpeed_mps, kMaxSpeed_mps, {"a", "entries", i}),
          in_range(b, -kMaxSpeed_mps, kMaxSpeed_mps, {"b", "entries", i})};
}

}  // namespace

template <>
struct Decoder<ExternalCmd> {
  static ExternalCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::ExternalCmd>(b, tmp);
    ExternalCmd m;
    m.seq = t->seq();
    m.group = group_name(t->group(), {"group"});
    const std::size_t n = count(t->members(), kMaxRobots, {"members"});
    if (n == 0) reject(RejectReason::out_of_range, {"members"}, "an external task needs at least one member");
    std::set<std::uint16_t> seen;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint16_t id = t->members()->Get(static_cast<flatbuffers::uoffset_t>(i));
      if (!seen.insert(id).second)
        reject(RejectReason::out_of_range, {"", "members", i}, "duplicate id " + std::to_string(id));
      m.members.push_back(id);
    }
    m.command_timeout_s =
        in_range(t->command_timeout_s(), kMinCommandTimeout_s, kMaxCommandTimeout_s, {"command_timeout_s"});
    m.si_offset_m = in_range(t->si_offset_m(), kMinSiOffset_m, kMaxSiOffset_m, {"si_offset_m"});
    return m;
  }
};

template <>
struct Decoder<VelocityCmd> {
  static VelocityCmd run(Bytes b, std::vector<std::uint64_t>& tmp) {
    const auto* t = verified_root<w::VelocityCmd>(b, tmp);
    VelocityCmd m;
    m.source = source_id(t->source());
    m.seq = t->seq();
    m.stamp_s = stamp(t->stamp_s(), {"stamp_s"});
    m.kind = velocity_kind(t->kind());
    const std::size_t n = count(t->entries(), kMaxRobots, {"entries"});
    std::set<std::uint16_t> seen;  // as decode<Poses> checks its ids
    for (std::size_t i = 0; i < n; ++i) {
      const auto e = element(t->entries(), i);
      if (!seen.insert(e.id()).second)
        reject(RejectReason::out_of_range, {"id", "entries", i}, "duplicate id " + std::to_string(e.id()));
      m.entries.push_back(velocity_entry(e, m.kind, i));
    }
    return m;
  }
};

}  // namespace codec

template Decoded<ExternalCmd> decode<ExternalCmd>(Bytes);
template Decoded<VelocityCmd> decode<VelocityCmd>(Bytes);

Decoded<VelocityFor> find_velocity(Bytes payload, std::uint16_t id) {
  std::vector<std::uint64_t> aligned;
  try {
    const auto* t = verified_root<w::VelocityCmd>(payload, aligned);
    VelocityFor v{source_id(t->source()), t->seq(), stamp(t->stamp_s(), {"stamp_s"}), velocity_kind(t->kind()), {}};
    const std::size_t n = count(t->entries(), kMaxRobots, {"entries"});
    for (std::size_t i = 0; i < n; ++i) {
      const auto e = element(t->entries(), i);  // copied out: the verifier does not check the structs' alignment
      if (e.id() != id) continue;
      v.entry = velocity_entry(e, v.kind, i);
      break;
    }
    return v;
  } catch (const Rejected& r) {
    return Decoded<VelocityFor>::failure(r.error);
  }
}

Buffer encode(const ExternalCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(96 + 2 * m.members.size());
  fbb.ForceDefaults(true);  // the timeout and offset written even at their defaults: no reader guesses them
  const auto group = fbb.CreateString(m.group);
  const auto members = fbb.CreateVector(m.members);
  fbb.Finish(w::CreateExternalCmd(fbb, &kVersion, m.seq, group, members, m.command_timeout_s, m.si_offset_m));
  return finish(fbb);
}

Buffer encode(const VelocityCmd& m) {
  flatbuffers::FlatBufferBuilder fbb(64 + 12 * m.entries.size());
  std::vector<w::VelocityEntry> entries;
  entries.reserve(m.entries.size());
  for (const auto& e : m.entries) entries.emplace_back(e.id, static_cast<float>(e.a), static_cast<float>(e.b));
  const auto vec = fbb.CreateVectorOfStructs(entries);
  fbb.Finish(
      w::CreateVelocityCmd(fbb, &kVersion, m.source, m.seq, m.stamp_s, static_cast<w::VelocityKind>(m.kind), vec));
  return finish(fbb);
}

}  // namespace jetswarm::bus

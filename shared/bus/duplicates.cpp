#include "jetswarm/bus/duplicates.hpp"

#include <bit>
#include <cstring>

#include "jetswarm_generated.h"

namespace jetswarm::bus {

namespace w = jetswarm::wire;

std::vector<std::string> split_endpoints(std::string_view list) {
  std::vector<std::string> out;
  while (!list.empty()) {
    const auto comma = list.find(',');
    std::string_view item = list.substr(0, comma);
    list = comma == std::string_view::npos ? std::string_view{} : list.substr(comma + 1);
    while (!item.empty() && (item.front() == ' ' || item.front() == '\t')) item.remove_prefix(1);
    while (!item.empty() && (item.back() == ' ' || item.back() == '\t')) item.remove_suffix(1);
    if (!item.empty()) out.emplace_back(item);
  }
  return out;
}

namespace {

/// A FlatBuffer's root table read in place with every offset bounds-checked (no verifier, no alignment
/// assumption: each read is a memcpy).
class RootTable {
 public:
  explicit RootTable(Bytes b) : b_(b) {
    std::uint32_t root = 0;
    if (!read(0, root)) return;
    std::int32_t to_vtable = 0;
    if (!read(root, to_vtable)) return;
    const std::int64_t vtable = static_cast<std::int64_t>(root) - to_vtable;
    std::uint16_t vtable_size = 0;
    if (vtable < 0 || !read(static_cast<std::size_t>(vtable), vtable_size)) return;
    table_ = root;
    vtable_ = static_cast<std::size_t>(vtable);
    vtable_size_ = vtable_size;
    ok_ = true;
  }
  bool ok() const { return ok_; }

  /// The scalar at vtable slot `vt`, its default when absent; nullopt when out of bounds.
  template <class T>
  std::optional<T> scalar(std::uint16_t vt, T absent) const {
    const auto at = field(vt);
    if (!at) return std::nullopt;
    if (*at == 0) return absent;
    T v{};
    if (!read(*at, v)) return std::nullopt;
    return v;
  }
  /// The string at slot `vt` ("" when absent); nullopt when out of bounds.
  std::optional<std::string_view> string(std::uint16_t vt) const {
    const auto at = field(vt);
    if (!at) return std::nullopt;
    if (*at == 0) return std::string_view{};
    std::uint32_t to_string = 0;
    if (!read(*at, to_string)) return std::nullopt;
    const std::size_t s = *at + to_string;
    std::uint32_t length = 0;
    if (!read(s, length) || s + 4 + length > b_.size()) return std::nullopt;
    return std::string_view(reinterpret_cast<const char*>(b_.data()) + s + 4, length);
  }

 private:
  template <class T>
  bool read(std::size_t at, T& out) const {
    if (at > b_.size() || b_.size() - at < sizeof(T)) return false;
    std::memcpy(&out, b_.data() + at, sizeof(T));
    return true;
  }
  /// The field's position in the buffer, 0 when absent; nullopt when malformed.
  std::optional<std::size_t> field(std::uint16_t vt) const {
    if (!ok_) return std::nullopt;
    if (vt + 2u > vtable_size_) return std::size_t{0};
    std::uint16_t offset = 0;
    if (!read(vtable_ + vt, offset)) return std::nullopt;
    return offset == 0 ? std::size_t{0} : table_ + offset;
  }

  Bytes b_;
  std::size_t table_ = 0;
  std::size_t vtable_ = 0;
  std::uint16_t vtable_size_ = 0;
  bool ok_ = false;
};

constexpr std::uint64_t kFnvOffset = 14695981039346656037ull;
constexpr std::uint64_t kFnvPrime = 1099511628211ull;
std::uint64_t fnv(std::uint64_t h, std::string_view s) {
  for (const char c : s) h = (h ^ static_cast<std::uint8_t>(c)) * kFnvPrime;
  return h;
}

std::optional<std::uint64_t> stamp_bits(const RootTable& t, std::uint16_t vt) {
  const auto s = t.scalar<double>(vt, 0.0);
  if (!s) return std::nullopt;
  return std::bit_cast<std::uint64_t>(*s);
}

/// A group command's key: its seq, from the source (topic, group).
std::optional<MessageKey> command_key(const RootTable& t, std::string_view topic, std::uint16_t seq_vt,
                                      std::uint16_t group_vt) {
  const auto seq = t.scalar<std::uint64_t>(seq_vt, 0);
  const auto group = t.string(group_vt);
  if (!seq || !group) return std::nullopt;
  return MessageKey{fnv(fnv(fnv(kFnvOffset, topic), std::string_view("\0", 1)), *group), *seq};
}

}  // namespace

std::optional<MessageKey> message_key(std::string_view topic, Bytes payload) {
  const auto parsed = parse_topic(topic);
  if (!parsed) return std::nullopt;
  const RootTable t(payload);
  if (!t.ok()) return std::nullopt;
  const std::uint64_t source = fnv(kFnvOffset, topic);
  const auto keyed = [&](std::optional<std::uint64_t> seq) -> std::optional<MessageKey> {
    if (!seq) return std::nullopt;
    return MessageKey{source, *seq};
  };
  switch (parsed->kind) {
    case TopicKind::poses:
    case TopicKind::pose: {
      // frame_seq mixed with the capture stamp: unsynchronised cameras (several swarm-vision) may share a
      // frame number, never a stamp too.
      static_assert(int{w::Poses::VT_FRAME_SEQ} == int{w::SinglePose::VT_FRAME_SEQ} &&
                    int{w::Poses::VT_CAPTURE_TIME_S} == int{w::SinglePose::VT_CAPTURE_TIME_S});
      const auto frame = t.scalar<std::uint64_t>(w::Poses::VT_FRAME_SEQ, 0);
      const auto stamp = stamp_bits(t, w::Poses::VT_CAPTURE_TIME_S);
      if (!frame || !stamp) return std::nullopt;
      return MessageKey{source, *frame ^ (*stamp * 0x9E3779B97F4A7C15ull)};
    }
    case TopicKind::obstacles: return keyed(stamp_bits(t, w::Obstacles::VT_STAMP_S));
    case TopicKind::state: return keyed(stamp_bits(t, w::State::VT_STAMP_S));
    case TopicKind::wheels: return keyed(stamp_bits(t, w::Wheels::VT_STAMP_S));
    case TopicKind::broker_stats: {
      // Two brokers' stats are two sources (2.2 broker_id): their stamps are on two clocks.
      const auto id = t.string(w::BrokerStats::VT_BROKER_ID);
      const auto stamp = stamp_bits(t, w::BrokerStats::VT_STAMP_S);
      if (!id || !stamp) return std::nullopt;
      return MessageKey{fnv(fnv(source, std::string_view("\0", 1)), *id), *stamp};
    }
    // Never a copy (3.0): merging an e-stop word twice is harmless, and dropping a repeated engage let robots
    // drive on after a release that did not name it (issue 30).
    case TopicKind::estop: return std::nullopt;
    case TopicKind::formation: return command_key(t, topic, w::FormationCmd::VT_SEQ, w::FormationCmd::VT_GROUP);
    case TopicKind::goal: return command_key(t, topic, w::GoalCmd::VT_SEQ, w::GoalCmd::VT_GROUP);
    case TopicKind::path: return command_key(t, topic, w::PathCmd::VT_SEQ, w::PathCmd::VT_GROUP);
    case TopicKind::params: return command_key(t, topic, w::ParamsCmd::VT_SEQ, w::ParamsCmd::VT_GROUP);
    case TopicKind::external: return command_key(t, topic, w::ExternalCmd::VT_SEQ, w::ExternalCmd::VT_GROUP);
    case TopicKind::velocity: {
      // One step of one sender: its source id mixed into the key (two scripts' seqs are unrelated).
      const auto from = t.scalar<std::uint64_t>(w::VelocityCmd::VT_SOURCE, 0);
      const auto seq = t.scalar<std::uint64_t>(w::VelocityCmd::VT_SEQ, 0);
      if (!from || !seq) return std::nullopt;
      return MessageKey{source ^ (*from * 0x9E3779B97F4A7C15ull), *seq};
    }
  }
  return std::nullopt;
}

DuplicateFilter::DuplicateFilter() : table_(std::make_unique<std::array<Source, kSources>>()) {}

bool DuplicateFilter::duplicate(const MessageKey& key) {
  auto& table = *table_;
  ++tick_;
  // Open addressing over a short probe run: the source's own slot, else a free one, else the least
  // recently heard of the run.
  constexpr std::size_t kProbe = 8;
  const std::size_t home = static_cast<std::size_t>((key.source * 0x9E3779B97F4A7C15ull) >> 32) % kSources;
  Source* slot = nullptr;
  Source* victim = nullptr;
  for (std::size_t i = 0; i < kProbe; ++i) {
    Source& s = table[(home + i) % kSources];
    if (s.last_heard != 0 && s.key == key.source) {
      slot = &s;
      break;
    }
    if (victim == nullptr || s.last_heard < victim->last_heard) victim = &s;
  }
  if (slot != nullptr) {
    for (std::uint32_t i = 0; i < slot->count; ++i)
      if (slot->seqs[i] == key.seq) {
        slot->last_heard = tick_;
        ++dropped_;
        return true;
      }
  } else {
    slot = victim;
    *slot = Source{};
    slot->key = key.source;
  }
  slot->last_heard = tick_;
  slot->seqs[slot->next] = key.seq;
  slot->next = static_cast<std::uint32_t>((slot->next + 1) % kWindow);
  if (slot->count < kWindow) ++slot->count;
  return false;
}

}  // namespace jetswarm::bus

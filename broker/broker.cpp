#include "jetswarm/broker/broker.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>
#include <zmq.h>

#include <malloc.h>
#include <algorithm>
#include <array>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <variant>
#include <zmq.hpp>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/bus/duplicates.hpp"
#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/bus/rejections.hpp"
#include "jetswarm/bus/topics.hpp"

namespace jetswarm::broker {

using jetswarm::Result;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

/// The topics the broker latches: a fixed set (docs/PROTOCOL.md, section 4), so no client can grow
/// it or crowd the real commands out with invented ones. The group commands are latched per (topic,
/// group), at most bus::kMaxGroups groups each (section 4a); obstacles per camera (since 2.1: each camera's
/// complete list), at most bus::kMaxCameras; the e-stop holds one slot.
struct LatchedTopic {
  std::string_view name;
  std::size_t max_slots;  // 1: one message; more: one per group (or camera), the slot key from the payload
};
constexpr std::array<LatchedTopic, 6> kLatchedTopics = {{{bus::kObstaclesTopic, bus::kMaxCameras},
                                                         {bus::kFormationTopic, bus::kMaxGroups},
                                                         {bus::kGoalTopic, bus::kMaxGroups},
                                                         {bus::kPathTopic, bus::kMaxGroups},
                                                         {bus::kParamsTopic, bus::kMaxGroups},
                                                         {bus::kEstopTopic, 1}}};
constexpr std::size_t kEstopTopic = 5;
static_assert(kLatchedTopics[kEstopTopic].name == bus::kEstopTopic);

constexpr std::size_t max_slots(std::size_t topic) { return kLatchedTopics[topic].max_slots; }
constexpr std::size_t kMaxSlots = [] {
  std::size_t n = 0;
  for (std::size_t t = 0; t < kLatchedTopics.size(); ++t) n += max_slots(t);
  return n;
}();

/// Index in kLatchedTopics, or -1.
int latched_topic(std::string_view topic) {
  for (std::size_t i = 0; i < kLatchedTopics.size(); ++i)
    if (topic == kLatchedTopics[i].name) return static_cast<int>(i);
  return -1;
}

/// Camera ids 0 .. kMaxCameras-1 in decimal, the slot keys of `obstacles` (fixed text: no allocation).
struct CameraKeys {
  std::array<std::array<char, 4>, bus::kMaxCameras> text{};
};
constexpr CameraKeys kCameraKeys = [] {
  static_assert(bus::kMaxCameras <= 1000);
  CameraKeys k;
  for (std::size_t i = 0; i < bus::kMaxCameras; ++i) {
    std::size_t n = i, len = i >= 100 ? 3 : i >= 10 ? 2 : 1;
    for (std::size_t d = len; d-- > 0; n /= 10) k.text[i][d] = static_cast<char>('0' + n % 10);
  }
  return k;
}();

/// The slot key of a decoded latched message: the group a group command names, the camera of an obstacle
/// list (decimal), "" for the e-stop. A view into `m` or into fixed text.
std::string_view group_of(const bus::Message& m) {
  return std::visit(
      [](const auto& cmd) -> std::string_view {
        using T = std::decay_t<decltype(cmd)>;
        if constexpr (std::is_same_v<T, bus::FormationCmd> || std::is_same_v<T, bus::GoalCmd> ||
                      std::is_same_v<T, bus::PathCmd> || std::is_same_v<T, bus::ParamsCmd>)
          return std::string_view(cmd.group);
        else if constexpr (std::is_same_v<T, bus::Obstacles>)
          return std::string_view(kCameraKeys.text[cmd.camera_id].data());  // decode bounds camera_id
        else
          return {};
      },
      m);
}

/// One (topic, group)'s last valid payload. Replaced in place: no allocation while the size does not
/// grow. Slots are never removed, so one is present from its first message on.
struct Slot {
  std::size_t topic = 0;  // index in kLatchedTopics
  std::string group;      // set once, when the slot is made; compared as a string_view
  bus::Buffer payload;
  std::uint64_t arrival = 0;  // the cache's arrival count when this payload came: the replay order
  Clock::time_point last_replay{};
  bool replay_pending = false;
};

/// The latched slots by topic. Each topic's vector is reserved to its bound at construction and never
/// grows past it, so it never reallocates and pointers to slots stay valid.
class LatchedSlots {
 public:
  LatchedSlots() {
    for (std::size_t t = 0; t < kLatchedTopics.size(); ++t) by_topic_[t].reserve(max_slots(t));
  }
  std::vector<Slot>& of(std::size_t topic) { return by_topic_[topic]; }
  const std::vector<Slot>& of(std::size_t topic) const { return by_topic_[topic]; }

  Slot* find(std::size_t topic, std::string_view group) {
    for (auto& s : by_topic_[topic])
      if (s.group == group) return &s;
    return nullptr;
  }
  /// A new empty slot for (topic, group), or nullptr when the topic holds its bound of groups already.
  Slot* add(std::size_t topic, std::string_view group) {
    auto& slots = by_topic_[topic];
    if (slots.size() >= max_slots(topic)) return nullptr;
    auto& s = slots.emplace_back();
    s.topic = topic;
    s.group = group;
    return &s;
  }
  /// Every slot, oldest arrival first, into `out` (cleared; its capacity kMaxSlots avoids allocating).
  template <typename SlotPtr, typename Pred>
  void in_arrival_order(std::vector<SlotPtr>& out, Pred&& pred) {
    out.clear();
    for (auto& slots : by_topic_)
      for (auto& s : slots)
        if (pred(s)) out.push_back(&s);
    std::sort(out.begin(), out.end(), [](const Slot* a, const Slot* b) { return a->arrival < b->arrival; });
  }

 private:
  std::array<std::vector<Slot>, kLatchedTopics.size()> by_topic_;
};

LatchedEntries to_entries(LatchedSlots& slots) {
  std::vector<const Slot*> order;
  order.reserve(kMaxSlots);
  slots.in_arrival_order(order, [](const Slot&) { return true; });
  LatchedEntries entries;
  entries.reserve(order.size());
  for (const Slot* s : order) entries.push_back({std::string(kLatchedTopics[s->topic].name), s->payload});
  return entries;
}

/// The sequence a latched message is ordered by: a command's seq, the obstacles' stamp.
double order_of(const bus::Message& m) {
  return std::visit(
      [](const auto& c) -> double {
        if constexpr (requires { c.seq; })
          return static_cast<double>(c.seq);  // ms since the epoch (swarmctl): exact in a double
        else if constexpr (requires { c.stamp_s; })
          return c.stamp_s;
        else
          return 0.0;
      },
      m);
}

struct TopicCounter {
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  std::uint64_t messages_at_last_stats = 0;
  std::uint64_t bytes_at_last_stats = 0;
};

/// Looks up counters by std::string_view: no std::string is built per forwarded message.
struct TopicHash {
  using is_transparent = void;
  std::size_t operator()(std::string_view s) const noexcept { return std::hash<std::string_view>{}(s); }
};
using Counters = std::unordered_map<std::string, TopicCounter, TopicHash, std::equal_to<>>;

/// Counts connected peers of one socket from its monitor events (accepted until disconnected,
/// keyed by file descriptor).
struct PeerCounter {
  const char* role;  // "publisher", "subscriber"
  zmq::socket_t monitor;
  std::set<std::uint32_t> peers;
};

/// At most one log line per period; says how many were held back.
class LogLimit {
 public:
  explicit LogLimit(std::chrono::milliseconds period = std::chrono::seconds(1)) : period_(period) {}
  /// True when a line may be logged now; `suppressed` is then the number held back since the last one.
  bool allow(Clock::time_point now, std::uint64_t& suppressed) {
    ++total_;
    if (logged_ && now - last_ < period_) {
      ++held_;
      return false;
    }
    suppressed = held_;
    held_ = 0;
    last_ = now;
    logged_ = true;
    return true;
  }
  std::uint64_t total() const { return total_; }

 private:
  std::chrono::milliseconds period_;
  Clock::time_point last_{};
  bool logged_ = false;
  std::uint64_t held_ = 0;
  std::uint64_t total_ = 0;
};

/// Writes the state file off the forwarding thread. Every snapshot carries a generation, and a write
/// never replaces a newer one on disk: the synchronous write of an engaged e-stop (write_now, on the
/// forwarding thread) may overtake a snapshot the writer thread still holds.
class Persister {
 public:
  explicit Persister(std::string path) : path_(std::move(path)), thread_([this] { run(); }) {}
  ~Persister() {
    {
      std::lock_guard lock(queue_mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }
  Persister(const Persister&) = delete;
  Persister& operator=(const Persister&) = delete;

  /// Returns at once; the writer thread writes the newest snapshot submitted.
  void submit(LatchedEntries snapshot, std::uint64_t generation) {
    {
      std::lock_guard lock(queue_mutex_);
      pending_ = std::move(snapshot);
      pending_generation_ = generation;
    }
    wake_.notify_one();
  }
  /// Written and fsync'd when it returns (unless a newer generation is already on disk).
  Result<> write_now(const LatchedEntries& snapshot, std::uint64_t generation) {
    std::lock_guard lock(file_mutex_);
    if (generation <= written_) return {};
    auto r = save_latched(path_, snapshot);
    if (r) written_ = generation;
    return r;
  }

 private:
  void run() {
    LogLimit errors;
    for (;;) {
      std::optional<LatchedEntries> snapshot;
      std::uint64_t generation = 0;
      {
        std::unique_lock lock(queue_mutex_);
        wake_.wait(lock, [&] { return pending_ || stop_; });
        if (!pending_) return;  // stopping, nothing left
        snapshot = std::move(pending_);
        pending_.reset();
        generation = pending_generation_;
      }
      if (const auto r = write_now(*snapshot, generation); !r) {
        std::uint64_t held = 0;
        // Retried with the next change; the final write at shutdown is synchronous.
        if (errors.allow(Clock::now(), held))
          spdlog::error("cannot persist the latched state: {} ({} more not logged)", r.error().message, held);
      }
    }
  }

  std::string path_;
  std::mutex queue_mutex_;
  std::condition_variable wake_;
  std::optional<LatchedEntries> pending_;
  std::uint64_t pending_generation_ = 0;
  bool stop_ = false;
  std::mutex file_mutex_;
  std::uint64_t written_ = 0;
  std::thread thread_;
};

}  // namespace

struct Broker::Impl {
  BrokerConfig config;
  // One I/O thread: with the forwarding thread that is one core each on a 2-core robot host; more I/O
  // threads only add wake-ups and cache traffic at these rates (docs/PERFORMANCE.md, broker settings).
  zmq::context_t context{1};
  zmq::socket_t zap{context, zmq::socket_type::rep};
  zmq::socket_t frontend{context, zmq::socket_type::xsub};
  zmq::socket_t backend{context, zmq::socket_type::xpub};
  std::optional<zmq::socket_t> peer;  // SUB to the peer broker's backend (latched topics only)
  PeerCounter publishers{"publisher", zmq::socket_t(context, zmq::socket_type::pair), {}};
  PeerCounter subscribers{"subscriber", zmq::socket_t(context, zmq::socket_type::pair), {}};
  std::string frontend_endpoint;
  std::string backend_endpoint;
  std::string broker_id;  // in its stats: "<host name> <backend endpoint>", one per broker of a standby pair
  std::string public_key;
  std::set<std::string> allowed_clients;  // raw 32-byte keys

  LatchedSlots latched;
  std::size_t latched_bytes = 0;
  std::uint64_t arrivals = 0;    // latched messages stored so far: each slot's arrival is its count
  std::uint64_t generation = 1;  // of the latched set; bumped on every change
  std::uint64_t submitted = 0;   // the generation last handed to the persister
  Clock::time_point last_submit{};
  // The e-stop (docs/PROTOCOL.md 4b): every word from the frontend, the peer and the state file merged; its
  // slot in `latched` holds estop.word(estop_seq), what is replayed and persisted.
  bus::EstopLatch estop;
  std::uint64_t estop_seq = 0;  // of the last word that changed it: what robots echo after a replay
  // The engages every state file that may be on disk holds (fsync'd, and in every snapshot submitted since): an
  // engage outside them is written synchronously before it is forwarded.
  std::vector<bus::EngageId> engages_on_disk;
  std::unique_ptr<Persister> persister;
  bool replay_pending = false;      // some slot is to be replayed (coalesced, see flush_replays)
  std::vector<Slot*> replay_order;  // flush_replays' scratch, reserved to kMaxSlots: never grows

  Counters counters;
  Clock::time_point started = Clock::now();
  Clock::time_point last_stats = started;
  // Latched topics whose payload did not decode (garbage, truncated, NaN, out of range) and cmd/
  // topics outside the fixed set: forwarded, never latched, counted and logged at most once a second.
  bus::RejectionLog rejected{"swarm-broker latched cache"};
  LogLimit over_bytes_log;
  LogLimit over_groups_log;
  LogLimit refused_log;    // CURVE: clients refused by ZAP
  LogLimit handshake_log;  // handshake failures from the monitors

  bus::Buffer aligned_payload;  // latch()'s 8-byte aligned copy of a latched payload; grows to the largest seen
  zmq::message_t topic_frame;   // reused for every message: the forwarding path allocates nothing itself
  zmq::message_t payload_frame;

  bool on_frontend();  // false when nothing was waiting
  /// One message from the peer: stored when newer than this broker's (topic, group), and then forwarded to
  /// this broker's subscribers when `forward`. False when nothing was waiting.
  bool on_peer(bool forward, bool* was_estop = nullptr);
  /// Takes the peer's replay before binding (BrokerConfig::peer); true when it answered.
  bool sync_from_peer();
  std::size_t taken_from_peer = 0;
  bool on_backend();
  void on_zap();
  void on_monitor(PeerCounter& peers);
  void publish_stats(Clock::time_point now);
  // malloc keeps what a closed subscriber's queue freed (tens of MB stayed resident): handed back to the
  // system at the next stats tick after a peer left (at most once per stats_period, off the message path).
  bool trim_due = false;
  void trim_memory() {
    if (!trim_due) return;
    trim_due = false;
    malloc_trim(0);
  }
  void persist(Clock::time_point now);
  void persist_now(const char* why);
  void flush_replays(Clock::time_point now);
  void latch(std::string_view topic, bool two_frames);
  enum class Stored { yes, too_many_groups, over_bytes };
  /// Puts `payload` in (topic, group)'s slot, the newest arrival, unless a bound forbids it.
  Stored store(std::size_t topic, std::string_view group, bus::Bytes payload);
  /// Merges an e-stop word; when it changed the state, the slot holds the new word and a new engage is on disk.
  /// True when it changed.
  bool merge_estop(const bus::EstopCmd& word, const char* from);
  void store_estop();
  void start_estop(bool from_peer);
};

namespace {

std::vector<zmq::message_t> recv_multipart(zmq::socket_t& s) {
  std::vector<zmq::message_t> frames;
  for (;;) {
    zmq::message_t m;
    if (!s.recv(m, zmq::recv_flags::dontwait)) break;
    const bool more = m.more();
    frames.push_back(std::move(m));
    if (!more) break;
  }
  return frames;
}

}  // namespace

Broker::Impl::Stored Broker::Impl::store(std::size_t topic, std::string_view group, bus::Bytes payload) {
  Slot* slot = latched.find(topic, group);
  if (!slot && latched.of(topic).size() >= max_slots(topic)) return Stored::too_many_groups;
  const std::size_t new_total = latched_bytes - (slot ? slot->payload.size() : 0) + payload.size();
  if (new_total > config.max_latched_bytes) return Stored::over_bytes;
  if (!slot) slot = latched.add(topic, group);
  slot->payload.assign(payload.begin(), payload.end());
  slot->arrival = ++arrivals;
  latched_bytes = new_total;
  ++generation;
  return Stored::yes;
}

void Broker::Impl::latch(std::string_view topic, bool two_frames) {
  const int index = latched_topic(topic);
  if (index < 0) {
    rejected.record(topic,
                    {bus::RejectReason::unknown_topic, "", "not a latched command topic: forwarded, not cached"});
    return;
  }
  if (!two_frames) {
    rejected.record(topic, {bus::RejectReason::bad_framing, "", "not [topic, payload]: forwarded, not cached"});
    return;
  }
  bus::Bytes payload{static_cast<const std::uint8_t*>(payload_frame.data()), payload_frame.size()};
  // The decoder copies a payload that is not 8-byte aligned (a small one lives inside the zmq_msg_t)
  // into a vector of its own; copied here instead, into a buffer kept for it, the decode allocates
  // nothing for a command without lists (a goal, an e-stop).
  if (reinterpret_cast<std::uintptr_t>(payload.data()) % alignof(std::uint64_t) != 0) {
    aligned_payload.assign(payload.begin(), payload.end());
    payload = aligned_payload;
  }
  // Only what the bus library's decoder accepts replaces the last good value.
  const auto decoded = bus::decode_message(topic, payload);
  if (!decoded) {
    rejected.record(topic, decoded.error());
    return;
  }
  const auto t = static_cast<std::size_t>(index);
  if (const auto* e = std::get_if<bus::EstopCmd>(&decoded.value())) {
    merge_estop(*e, "engaged e-stop");
    return;
  }
  const std::string_view group = group_of(decoded.value());
  // Cached before forwarding, so a replay triggered by a subscription processed later never sends an
  // older value after this one.
  const Stored stored = store(t, group, payload);
  std::uint64_t held = 0;
  if (stored == Stored::too_many_groups && over_groups_log.allow(Clock::now(), held))
    spdlog::warn(
        "latched store: '{}' of group '{}' would be group {} > {} of this topic: forwarded, not cached ({} more not "
        "logged, {} in total)",
        topic, group, max_slots(t) + 1, max_slots(t), held, over_groups_log.total());
  if (stored == Stored::over_bytes && over_bytes_log.allow(Clock::now(), held))
    spdlog::warn(
        "latched store full: '{}' of {} bytes would make more than {} bytes: forwarded, not cached ({} more not "
        "logged, {} in total)",
        topic, payload.size(), config.max_latched_bytes, held, over_bytes_log.total());
}

bool Broker::Impl::merge_estop(const bus::EstopCmd& word, const char* from) {
  const bool was_engaged = estop.engaged();
  if (!estop.merge(word)) return false;
  estop_seq = word.seq;
  store_estop();
  const auto& now = estop.active();
  if (!std::includes(engages_on_disk.begin(), engages_on_disk.end(), now.begin(), now.end())) persist_now(from);
  if (was_engaged != estop.engaged())
    spdlog::warn("e-stop {} (seq {}, {} engage(s) in force)", estop.engaged() ? "ENGAGED" : "released", word.seq,
                 now.size());
  return true;
}

void Broker::Impl::store_estop() {
  const bus::Buffer word = bus::encode(estop.word(estop_seq));
  Slot* slot = latched.find(kEstopTopic, "");
  if (!slot) slot = latched.add(kEstopTopic, "");
  latched_bytes = latched_bytes - slot->payload.size() + word.size();  // bounded: at most 1.2 KB
  slot->payload = word;
  slot->arrival = ++arrivals;
  ++generation;
}

bool Broker::Impl::on_frontend() {
  if (!frontend.recv(topic_frame, zmq::recv_flags::dontwait)) return false;
  bool more = topic_frame.more();
  const bool has_payload = more && frontend.recv(payload_frame, zmq::recv_flags::dontwait).has_value();
  more = has_payload && payload_frame.more();
  const std::string_view topic = topic_frame.to_string_view();
  const std::size_t bytes = topic_frame.size() + (has_payload ? payload_frame.size() : 0);

  auto it = counters.find(topic);
  if (it == counters.end()) {
    // A bounded table: a client inventing topics must not grow the broker's memory.
    it = counters.size() < config.max_counted_topics ? counters.try_emplace(std::string(topic)).first
                                                     : counters.try_emplace("(other)").first;
  }
  ++it->second.messages;
  it->second.bytes += bytes;

  if (bus::is_latched(topic)) latch(topic, has_payload && !more);
  // Frames are handed to libzmq as they are (send moves the message: no copy of the payload).
  if (!has_payload) {
    backend.send(topic_frame, zmq::send_flags::dontwait);
    return true;
  }
  backend.send(topic_frame, zmq::send_flags::sndmore | zmq::send_flags::dontwait);
  backend.send(payload_frame, more ? zmq::send_flags::sndmore | zmq::send_flags::dontwait : zmq::send_flags::dontwait);
  while (more) {  // more than two frames: not a jetswarm message, forwarded all the same
    if (!frontend.recv(payload_frame, zmq::recv_flags::dontwait)) break;
    more = payload_frame.more();
    it->second.bytes += payload_frame.size();
    backend.send(payload_frame,
                 more ? zmq::send_flags::sndmore | zmq::send_flags::dontwait : zmq::send_flags::dontwait);
  }
  return true;
}

bool Broker::Impl::on_peer(bool forward, bool* was_estop) {
  zmq::message_t topic_msg;
  zmq::message_t payload_msg;
  if (!peer->recv(topic_msg, zmq::recv_flags::dontwait)) return false;
  if (!topic_msg.more()) return true;
  (void)peer->recv(payload_msg);
  if (payload_msg.more()) {  // not [topic, payload]: drained, ignored
    zmq::message_t extra;
    while (peer->recv(extra, zmq::recv_flags::dontwait) && extra.more()) {
    }
    return true;
  }
  const std::string_view topic = topic_msg.to_string_view();
  const int index = latched_topic(topic);
  if (index < 0) return true;
  const bus::Buffer payload(static_cast<const std::uint8_t*>(payload_msg.data()),
                            static_cast<const std::uint8_t*>(payload_msg.data()) + payload_msg.size());
  const auto decoded = bus::decode_message(topic, payload);
  if (!decoded) {
    rejected.record(topic, decoded.error());
    return true;
  }
  const auto t = static_cast<std::size_t>(index);
  if (const auto* e = std::get_if<bus::EstopCmd>(&decoded.value())) {
    if (was_estop) *was_estop = true;
    // Merged, never ordered: the peer's word can release only what it names (docs/PROTOCOL.md 4b). What changed
    // this broker's state goes to its subscribers as this broker's whole word.
    if (merge_estop(*e, "engaged e-stop from the peer") && forward) {
      ++taken_from_peer;
      const Slot* slot = latched.find(kEstopTopic, "");
      backend.send(zmq::buffer(topic.data(), topic.size()), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
      backend.send(zmq::buffer(slot->payload.data(), slot->payload.size()), zmq::send_flags::dontwait);
      spdlog::info("peer: merged its e-stop word ({} engage(s) in force here now)", estop.active().size());
    }
    return true;
  }
  const std::string_view group = group_of(decoded.value());  // the slot key: group, or camera of obstacles
  if (const Slot* mine = latched.find(t, group)) {
    const auto own = bus::decode_message(topic, mine->payload);
    // Equal: the same message (it reached both brokers); this broker's is kept, nothing is forwarded.
    if (own && order_of(decoded.value()) <= order_of(own.value())) return true;
  }
  if (store(t, group, payload) != Stored::yes) return true;
  ++taken_from_peer;
  if (forward) {
    backend.send(zmq::buffer(topic.data(), topic.size()), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    backend.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
    spdlog::info("peer: took '{}' (group '{}') that reached only the peer", topic, group);
  }
  return true;
}

bool Broker::Impl::sync_from_peer() {
  const auto endpoints = bus::split_endpoints(*config.peer);
  peer.emplace(context, zmq::socket_type::sub);
  peer->set(zmq::sockopt::linger, 0);
  peer->set(zmq::sockopt::reconnect_ivl, 100);
  peer->set(zmq::sockopt::reconnect_ivl_max, 2000);
  if (config.curve) {  // both brokers hold the one key pair clients trust; the peer lists its public key
    peer->set(zmq::sockopt::curve_serverkey, public_key);
    peer->set(zmq::sockopt::curve_publickey, public_key);
    peer->set(zmq::sockopt::curve_secretkey, config.curve->secret_z85);
  }
  for (const auto& ep : endpoints) peer->connect(ep);
  for (const auto& lt : kLatchedTopics) peer->set(zmq::sockopt::subscribe, lt.name);
  // The peer replays every latched slot on these subscriptions (the e-stop is always among them); the
  // replay is taken as complete once the e-stop came and nothing followed for a quiet spell.
  constexpr auto kQuiet = std::chrono::milliseconds(300);
  const auto start = Clock::now();
  const auto deadline = start + config.peer_wait;
  bool heard_estop = false;
  auto last = start;
  for (;;) {
    const auto now = Clock::now();
    if (now >= deadline || (heard_estop && now - last >= kQuiet)) break;
    zmq::pollitem_t item{peer->handle(), 0, ZMQ_POLLIN, 0};
    const auto wait = std::min(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now), kQuiet);
    if (zmq::poll(&item, 1, std::max(wait, std::chrono::milliseconds(1))) == 0) continue;
    while (on_peer(false, &heard_estop)) last = Clock::now();
  }
  const double waited = std::chrono::duration<double>(Clock::now() - start).count();
  if (!heard_estop) {
    spdlog::warn("peer {} did not answer within {:.1f} s: starting from the state file alone", *config.peer, waited);
    return false;
  }
  spdlog::info("peer {}: took {} latched message(s) newer than the state file's in {:.2f} s", *config.peer,
               taken_from_peer, waited);
  return true;
}

bool Broker::Impl::on_backend() {
  zmq::message_t sub;
  if (!backend.recv(sub, zmq::recv_flags::dontwait)) return false;
  // Subscription messages: 0x01 + prefix (subscribe) or 0x00 + prefix (unsubscribe). XPUB_VERBOSE
  // passes every subscribe, also repeats, so a re-subscribing robot gets the replay too.
  // They are not forwarded: the frontend subscribes to everything (see create()).
  if (sub.size() < 1 || *static_cast<const std::uint8_t*>(sub.data()) != 1) return true;
  const std::string_view prefix = sub.to_string_view().substr(1);
  for (std::size_t t = 0; t < kLatchedTopics.size(); ++t) {
    if (!kLatchedTopics[t].name.starts_with(prefix)) continue;
    for (auto& slot : latched.of(t)) slot.replay_pending = replay_pending = true;
  }
  return true;
}

void Broker::Impl::flush_replays(Clock::time_point now) {
  // Coalesced: each (topic, group) goes out at most once per replay interval, however many
  // subscriptions asked for it, so a subscription flood costs at most one message per latched slot
  // per interval to each subscriber (issue 13 item 5). In arrival order, oldest first: a slot that
  // must still wait holds back the newer ones, so the newest formation naming a robot reaches it last
  // and its membership wins. A subscriber waits at most one interval.
  latched.in_arrival_order(replay_order, [](const Slot& s) { return s.replay_pending; });
  replay_pending = false;
  for (Slot* slot : replay_order) {
    if (replay_pending || now - slot->last_replay < config.replay_min_interval) {
      replay_pending = true;  // this one and every newer one: the next flush
      continue;
    }
    const auto topic = kLatchedTopics[slot->topic].name;
    backend.send(zmq::buffer(topic.data(), topic.size()), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    backend.send(zmq::buffer(slot->payload.data(), slot->payload.size()), zmq::send_flags::dontwait);
    slot->last_replay = now;
    slot->replay_pending = false;
  }
}

void Broker::Impl::on_zap() {
  auto frames = recv_multipart(zap);
  // ZAP 1.0 (rfc.zeromq.org/spec/27): version, request id, domain, address, identity, mechanism, credentials...
  if (frames.size() < 6) return;
  const std::string version = frames[0].to_string();
  const std::string mechanism = frames[5].to_string();
  bool allowed = false;
  std::string who = "(no key)";
  if (mechanism == "CURVE" && frames.size() >= 7 && frames[6].size() == 32) {
    const std::string key = frames[6].to_string();
    allowed = allowed_clients.contains(key);
    char z85[41];
    zmq_z85_encode(z85, static_cast<const std::uint8_t*>(frames[6].data()), 32);
    who = z85;
  }
  std::uint64_t held = 0;
  if (!allowed && refused_log.allow(Clock::now(), held))
    spdlog::warn("refused client {} from {} ({}); {} more refusals not logged, {} in total", who, frames[3].to_string(),
                 mechanism, held, refused_log.total());
  const std::string status = allowed ? "200" : "400";
  const std::string text = allowed ? "OK" : "key not allowed";
  zap.send(zmq::buffer(version), zmq::send_flags::sndmore);
  zap.send(frames[1], zmq::send_flags::sndmore);
  zap.send(zmq::buffer(status), zmq::send_flags::sndmore);
  zap.send(zmq::buffer(text), zmq::send_flags::sndmore);
  zap.send(zmq::buffer(allowed ? who : std::string()), zmq::send_flags::sndmore);  // user id
  zap.send(zmq::message_t(), zmq::send_flags::none);                               // metadata
}

void Broker::Impl::on_monitor(PeerCounter& peers) {
  auto frames = recv_multipart(peers.monitor);
  if (frames.size() < 2 || frames[0].size() < 6) return;
  std::uint16_t event = 0;
  std::uint32_t fd = 0;
  std::memcpy(&event, frames[0].data(), 2);
  std::memcpy(&fd, static_cast<const char*>(frames[0].data()) + 2, 4);
  if (event == ZMQ_EVENT_ACCEPTED) {
    peers.peers.insert(fd);
    spdlog::debug("{} joined ({} connected)", peers.role, peers.peers.size());
  } else if (event == ZMQ_EVENT_DISCONNECTED && peers.peers.erase(fd) > 0) {
    spdlog::debug("{} left ({} connected)", peers.role, peers.peers.size());
    trim_due = true;  // its queue (up to subscriber_hwm messages) is freed once libzmq closes the pipe
  } else if (event == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH || event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL ||
             event == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL) {
    std::uint64_t held = 0;
    if (handshake_log.allow(Clock::now(), held))
      spdlog::info("{} handshake failed (event {}, value {}); {} more not logged, {} in total", peers.role, event, fd,
                   held, handshake_log.total());
  }
}

void Broker::Impl::publish_stats(Clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - last_stats).count();
  bus::BrokerStats stats;
  stats.stamp_s = seconds(now);
  stats.uptime_s = std::chrono::duration<double>(now - started).count();
  stats.subscribers = static_cast<std::uint32_t>(subscribers.peers.size());
  stats.publishers = static_cast<std::uint32_t>(publishers.peers.size());
  stats.broker_id = broker_id;
  for (auto& [topic, c] : counters) {
    bus::TopicStats t;
    t.topic = topic;
    t.messages = c.messages;
    t.bytes = c.bytes;
    t.messages_per_s = dt > 0 ? static_cast<double>(c.messages - c.messages_at_last_stats) / dt : 0.0;
    t.bytes_per_s = dt > 0 ? static_cast<double>(c.bytes - c.bytes_at_last_stats) / dt : 0.0;
    c.messages_at_last_stats = c.messages;
    c.bytes_at_last_stats = c.bytes;
    stats.topics.push_back(std::move(t));
  }
  last_stats = now;
  const auto payload = bus::encode(stats);
  const auto topic = bus::kBrokerStatsTopic;
  backend.send(zmq::buffer(topic.data(), topic.size()), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
  backend.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
}

void Broker::Impl::persist(Clock::time_point now) {
  if (!persister || generation == submitted || now - last_submit < config.persist_min_interval) return;
  // A snapshot of at most max_latched_bytes, copied here; written and fsync'd by the writer thread.
  persister->submit(to_entries(latched), generation);
  submitted = generation;
  last_submit = now;
  // The file holds the old snapshot or this one from any moment now: only engages in both are surely on disk.
  std::vector<bus::EngageId> both;
  std::set_intersection(engages_on_disk.begin(), engages_on_disk.end(), estop.active().begin(), estop.active().end(),
                        std::back_inserter(both));
  engages_on_disk = std::move(both);
}

void Broker::Impl::persist_now(const char* why) {
  if (!persister) return;
  if (const auto r = persister->write_now(to_entries(latched), generation); !r) {
    spdlog::error("cannot persist the latched state ({}): {}", why, r.error().message);
    return;
  }
  submitted = generation;
  engages_on_disk = estop.active();
}

namespace {

/// Whether the state file was written within the resume window (a crash and systemd's restart, not a power-up).
bool written_recently(const BrokerConfig& config) {
  if (!config.state_file || config.estop_resume_window.count() <= 0) return false;
  std::error_code ec;
  const auto written = std::filesystem::last_write_time(*config.state_file, ec);
  return !ec && std::filesystem::file_time_type::clock::now() - written <= config.estop_resume_window;
}

}  // namespace

/// The e-stop at start (docs/PROTOCOL.md 4b): the file's and the peer's words, merged. A broker that cannot show
/// its state is complete holds a power-up engage of its own, which only an operator who sees it can release:
/// after a pause (no file, or one older than the resume window: the lab powering up), or alone although it has a
/// peer (an engage may have reached only the peer while this broker was down). A lone broker's quick restart, or
/// one whose peer answered, serves the merged state: a word releases nothing it does not name.
void Broker::Impl::start_estop(bool from_peer) {
  const bool complete = from_peer || (!config.peer && written_recently(config));
  if (!complete) {
    const bus::EngageId id = bus::new_engage_id();
    estop.engage(id);
    spdlog::warn("e-stop engaged at start (engage {:016x}): {}", id,
                 config.peer ? "the peer did not answer, so an engage may have reached it alone"
                             : "no state file written within the resume window (a power-up)");
  } else if (!estop.engaged()) {
    spdlog::warn("e-stop released at start: the {} holds no engage it does not also release",
                 from_peer ? "peer's and the state file's merged word" : "recent state file");
  }
  if (!from_peer) ++estop_seq;  // a new word: robots that echo it show they heard this broker (the peer's: as it is)
  store_estop();
}

namespace {
// A state file this broker cannot read: kept for a person to look at (renamed), and the broker starts without
// it, as after a power-up (its e-stop engaged unless the peer answers): a standby pair gets its second broker
// back (systemd restarts it, and it would only fail again); nothing the file held is served or lost.
Result<LatchedEntries> set_aside(const std::string& path, const Error& why) {
  std::error_code ec;
  std::filesystem::rename(path, unreadable_path(path), ec);
  if (ec)
    return Result<LatchedEntries>::failure(why.message + "; and it cannot be moved aside to " + unreadable_path(path) +
                                           ": " + ec.message() + " (move or delete it)");
  spdlog::error("{}: moved to {}; starting without it, e-stop engaged unless the peer answers", why.message,
                unreadable_path(path));
  return LatchedEntries{};
}
}  // namespace

Result<std::unique_ptr<Broker>> Broker::create(const BrokerConfig& config) {
  using R = Result<std::unique_ptr<Broker>>;
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  try {
    if (config.state_file) {
      auto loaded = load_latched(*config.state_file);
      if (!loaded && loaded.error().code == kMalformedStateFile) loaded = set_aside(*config.state_file, loaded.error());
      if (!loaded) return R::failure(loaded.error());
      std::size_t kept = 0;
      // In the file's order, its arrival order: each entry is the newest of its (topic, group) so far.
      for (const auto& [topic, payload] : loaded.value()) {
        // A state file written before the cache validated may hold junk: it is not served.
        const int index = latched_topic(topic);
        if (index < 0) {
          spdlog::warn("{}: dropped '{}': not a latched topic", *config.state_file, topic);
          continue;
        }
        const auto d = bus::decode_message(topic, payload);
        if (!d) {
          spdlog::warn("{}: dropped '{}': {}", *config.state_file, topic, d.error().message());
          continue;
        }
        const auto t = static_cast<std::size_t>(index);
        if (const auto* e = std::get_if<bus::EstopCmd>(&d.value())) {
          impl->merge_estop(*e, "state file");
          ++kept;
          continue;
        }
        const std::string_view group = group_of(d.value());
        switch (impl->store(t, group, payload)) {
          case Impl::Stored::yes: ++kept; break;
          case Impl::Stored::too_many_groups:
            spdlog::warn("{}: dropped '{}' of group '{}': at most {} groups are latched per topic", *config.state_file,
                         topic, group, max_slots(t));
            break;
          case Impl::Stored::over_bytes:
            spdlog::warn("{}: dropped '{}': the latched store is bounded to {} bytes", *config.state_file, topic,
                         config.max_latched_bytes);
            break;
        }
      }
      spdlog::info("loaded {} latched message(s) from {}", kept, *config.state_file);
    }
    // The peer's latched state, before binding: no subscriber is served anything older than the peer holds.
    if (config.curve) {
      auto pub = bus::public_key_of(config.curve->secret_z85);
      if (!pub) return R::failure("CURVE secret key: " + pub.error().message);
      impl->public_key = pub.value();
    }
    const bool from_peer = config.peer && impl->sync_from_peer();
    impl->start_estop(from_peer);
    impl->replay_order.reserve(kMaxSlots);

    for (zmq::socket_t* s : {&impl->frontend, &impl->backend}) {
      s->set(zmq::sockopt::linger, 0);
      if (config.curve) {
        s->set(zmq::sockopt::curve_server, 1);
        s->set(zmq::sockopt::curve_secretkey, config.curve->secret_z85);
        s->set(zmq::sockopt::zap_domain, "jetswarm");
      }
    }
    if (config.curve) {
      for (const auto& k : config.curve->allowed_public_z85) {
        if (k == config.curve->secret_z85)
          return R::failure(
              "the CURVE secret key is also listed as an allowed client's public key: a public key "
              "given as the broker's secret?");
        std::uint8_t raw[32];
        if (k.size() != 40 || !zmq_z85_decode(raw, k.c_str()))
          return R::failure("allowed client key '" + k + "' is not Z85");
        impl->allowed_clients.insert(std::string(reinterpret_cast<const char*>(raw), 32));
      }
      // The ZAP endpoint is fixed by the spec, one per context: the broker owns its context.
      impl->zap.bind("inproc://zeromq.zap.01");
    }
    impl->frontend.set(zmq::sockopt::rcvhwm, config.publisher_hwm);
    impl->frontend.set(zmq::sockopt::maxmsgsize, config.max_message_bytes);
    impl->backend.set(zmq::sockopt::sndhwm, config.subscriber_hwm);
    // A subscriber that cannot keep up loses messages at its high-water mark; it never holds up the
    // broker or the other subscribers (XPUB_NODROP would block the send).
    impl->backend.set(zmq::sockopt::xpub_nodrop, 0);
    impl->backend.set(zmq::sockopt::xpub_verbose, 1);

    const auto monitor = [&](zmq::socket_t& s, PeerCounter& peers, const char* name) {
      const std::string ep = std::string("inproc://monitor-") + name;
      const int events = ZMQ_EVENT_ACCEPTED | ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH |
                         ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL;
      if (zmq_socket_monitor(s.handle(), ep.c_str(), events) != 0) throw zmq::error_t();
      peers.monitor.connect(ep);
    };
    monitor(impl->frontend, impl->publishers, "frontend");
    monitor(impl->backend, impl->subscribers, "backend");

    try {
      impl->frontend.bind(config.frontend);
    } catch (const zmq::error_t& e) {
      return R::failure("cannot bind the frontend to '" + config.frontend + "': " + e.what());
    }
    try {
      impl->backend.bind(config.backend);
    } catch (const zmq::error_t& e) {
      return R::failure("cannot bind the backend to '" + config.backend + "': " + e.what());
    }
    impl->frontend_endpoint = impl->frontend.get(zmq::sockopt::last_endpoint);
    impl->backend_endpoint = impl->backend.get(zmq::sockopt::last_endpoint);
    std::array<char, 256> host{};
    if (gethostname(host.data(), host.size() - 1) != 0) host[0] = '\0';
    impl->broker_id = std::string(host.data()) + " " + impl->backend_endpoint;
    // XSUB starts with no subscriptions: ask publishers for everything, so statistics and the
    // last-value cache see every topic even before anyone subscribes. Subscribers' own
    // subscriptions then only matter to the backend's filtering.
    const std::uint8_t all = 1;
    impl->frontend.send(zmq::buffer(&all, 1));
    // Written once now, so a state file that cannot be written is the operator's error at start,
    // not a log line at the first command.
    if (config.state_file) {
      impl->persister = std::make_unique<Persister>(*config.state_file);
      if (const auto r = impl->persister->write_now(to_entries(impl->latched), impl->generation); !r)
        return R::failure("cannot write the state file: " + r.error().message);
      impl->submitted = impl->generation;
      impl->engages_on_disk = impl->estop.active();
    }
  } catch (const zmq::error_t& e) {
    return R::failure(std::string("ZeroMQ: ") + e.what());
  }
  return std::unique_ptr<Broker>(new Broker(std::move(impl)));
}

Broker::Broker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Broker::~Broker() {
  // Monitors must stop before their sockets close.
  zmq_socket_monitor(impl_->frontend.handle(), nullptr, 0);
  zmq_socket_monitor(impl_->backend.handle(), nullptr, 0);
}

void Broker::run(const std::atomic<bool>& stop) {
  auto& m = *impl_;
  spdlog::info("routing: publishers -> {} , subscribers -> {}{}", m.frontend_endpoint, m.backend_endpoint,
               m.config.curve ? " (CURVE on)" : "");
  std::vector<zmq::pollitem_t> items = {
      {m.frontend.handle(), 0, ZMQ_POLLIN, 0},
      {m.backend.handle(), 0, ZMQ_POLLIN, 0},
      {m.publishers.monitor.handle(), 0, ZMQ_POLLIN, 0},
      {m.subscribers.monitor.handle(), 0, ZMQ_POLLIN, 0},
      {m.zap.handle(), 0, ZMQ_POLLIN, 0},
  };
  if (m.peer) items.push_back({m.peer->handle(), 0, ZMQ_POLLIN, 0});
  while (!stop.load()) {
    try {
      // Short while a replay waits for its interval; otherwise the stop flag's 100 ms bound.
      zmq::poll(items, m.replay_pending ? std::chrono::milliseconds(2) : std::chrono::milliseconds(20));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;  // a signal: the loop condition decides
      throw;
    }
    // Bounded batches so the subscription side and the stats timer are never starved by a flood.
    if (items[1].revents & ZMQ_POLLIN) {
      for (int i = 0; i < 1000 && m.on_backend(); ++i) {
      }
    }
    if (items[0].revents & ZMQ_POLLIN) {
      for (int i = 0; i < 1000 && m.on_frontend(); ++i) {
      }
    }
    if (items[2].revents & ZMQ_POLLIN) m.on_monitor(m.publishers);
    if (items[3].revents & ZMQ_POLLIN) m.on_monitor(m.subscribers);
    if (items[4].revents & ZMQ_POLLIN) m.on_zap();
    if (m.peer && (items[5].revents & ZMQ_POLLIN)) {
      for (int i = 0; i < 1000 && m.on_peer(true); ++i) {
      }
    }
    const auto now = Clock::now();
    if (m.replay_pending) m.flush_replays(now);
    if (now - m.last_stats >= m.config.stats_period) {
      m.publish_stats(now);
      m.trim_memory();
    }
    m.persist(now);
  }
  m.persist_now("shutdown");
  m.persister.reset();
  spdlog::info("stopped");
}

const std::string& Broker::frontend_endpoint() const { return impl_->frontend_endpoint; }
const std::string& Broker::backend_endpoint() const { return impl_->backend_endpoint; }
const std::string& Broker::public_key() const { return impl_->public_key; }

}  // namespace jetswarm::broker

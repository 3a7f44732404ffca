// swarm-broker: an XSUB (frontend, publishers connect) to XPUB (backend, subscribers connect)
// proxy with a last-value cache for the latched topics (cmd/*, obstacles), persisted to a file,
// per-topic statistics on stats/broker, and optional CURVE authentication. It routes by topic; the
// only payloads it decodes are those of the latched topics (a fixed set: obstacles and the five
// cmd/ topics), so that only messages the bus library accepts are cached and persisted. The group
// commands (cmd/formation, cmd/goal, cmd/path, cmd/params) are latched per (topic, group).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::broker {

struct CurveServerConfig {
  std::string secret_z85;                       // the broker's secret key
  std::vector<std::string> allowed_public_z85;  // clients allowed to publish or subscribe
};

struct BrokerConfig {
  std::string frontend = "tcp://*:5555";
  std::string backend = "tcp://*:5556";
  std::optional<std::string> state_file;  // latched messages persisted here and reloaded at start
  // A broker restarted within this time of its state file's last write (a crash, systemd's restart)
  // serves the e-stop as it was set, so robots resume once poses flow again; after a longer pause (the
  // lab powering up) it serves the e-stop engaged until an operator resumes. 0: always engaged.
  std::chrono::seconds estop_resume_window{30};
  // The standby broker's peer (docs/DEPLOY.md, "Standby broker"): the other broker's backend. Before it
  // binds, this broker takes the peer's latched state (waiting at most peer_wait for its replay) and keeps
  // of each (topic, group) the newer of the peer's and the state file's (by seq; obstacles by stamp), so a
  // restart never serves an older command than the peer holds, the e-stop included. While it runs it keeps
  // following the peer's latched topics the same way (a command that reached only the peer is taken and
  // served too). Absent (no replay within peer_wait): logged, and the state file alone as without a peer.
  std::optional<std::string> peer;
  std::chrono::milliseconds peer_wait{2000};
  std::optional<CurveServerConfig> curve;
  // Messages queued per subscriber before the broker drops for it, and from each publisher. A queue is
  // bounded in bytes by its HWM x max_message_bytes (what a subscriber that never reads holds in the
  // broker): 1000 x 64 KiB = 62.5 MiB (10 000 x 256 KiB was 2.5 GiB; docs/PROTOCOL.md 4). Not fewer: a burst
  // the broker forwards before its I/O thread drains the pipe counts too (256 dropped 45 of 300 junk topics).
  int subscriber_hwm = 1000;
  int publisher_hwm = 10000;  // fills only while the broker's own thread stops reading
  // Larger frames close the publisher's connection: poses of 1600 robots (40 bytes each), any obstacle list
  // (bus::kMaxObstacles circles of 24 bytes).
  std::int64_t max_message_bytes = 64 * 1024;
  std::chrono::milliseconds stats_period{1000};
  std::chrono::milliseconds persist_min_interval{200};  // bounds disk writes under a command flood
  // The latched store (obstacles, cmd/estop, and the four group commands of at most bus::kMaxGroups
  // groups each) holds at most this many payload bytes; a message that would exceed it, or name one
  // group too many, is forwarded but not cached (logged at most once a second).
  std::size_t max_latched_bytes = 1024 * 1024;
  // A latched (topic, group) is replayed at most once per interval, however many subscriptions ask for it.
  std::chrono::milliseconds replay_min_interval{20};
  std::size_t max_counted_topics = 4096;  // beyond this, statistics go under "(other)"
};

/// One latched message as the state file keeps it (its group is in the payload).
struct LatchedEntry {
  std::string topic;
  bus::Buffer payload;
  bool operator==(const LatchedEntry&) const = default;
};
/// The latched messages in the order they arrived, oldest first: one per topic for obstacles and
/// cmd/estop, one per (topic, group) for the group commands. A replay sends them in this order.
using LatchedEntries = std::vector<LatchedEntry>;

/// The newest entry of `topic` (the last one in arrival order), or nullptr.
const LatchedEntry* find_latched(const LatchedEntries& entries, std::string_view topic);

/// Reads a state file (entries in the file's order: arrival order). A missing file is an empty
/// cache; an unreadable or malformed one is an error naming the file (malformed: code kMalformedStateFile).
jetswarm::Result<LatchedEntries> load_latched(const std::string& path);
/// load_latched's code for a file that is not a state file this broker reads (truncated, corrupt, another
/// major): the broker moves it aside (unreadable_path) and starts without it, its e-stop engaged.
inline constexpr int kMalformedStateFile = 1;
inline std::string unreadable_path(const std::string& path) { return path + ".unreadable"; }
/// Writes atomically: a temporary file in the same directory, fsync, rename over `path`.
jetswarm::Result<> save_latched(const std::string& path, const LatchedEntries& latched);

class Broker {
 public:
  /// Binds both sockets and loads the state file. Errors (bind failure, bad state file, bad CURVE
  /// keys) come back as a message for the operator.
  static jetswarm::Result<std::unique_ptr<Broker>> create(const BrokerConfig& config);
  ~Broker();
  Broker(const Broker&) = delete;
  Broker& operator=(const Broker&) = delete;

  /// Routes until `stop` becomes true (checked at least every 100 ms); then persists and returns.
  void run(const std::atomic<bool>& stop);

  /// Endpoints actually bound (ports filled in when binding to port 0 or '*').
  const std::string& frontend_endpoint() const;
  const std::string& backend_endpoint() const;
  /// The broker's CURVE public key (empty without CURVE).
  const std::string& public_key() const;

  struct Impl;

 private:
  explicit Broker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace jetswarm::broker

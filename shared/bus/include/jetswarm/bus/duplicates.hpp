// Several brokers (a standby broker, docs/DEPLOY.md): a client's sockets connect to every broker in a
// comma-separated endpoint list, so a subscriber receives each message once per broker. It keeps the first
// copy and drops the others by (source, sequence number), read from the payload in place
// (docs/PROTOCOL.md, "Several brokers: duplicates"); no message needs a new field for it.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::bus {

/// The endpoints of a comma-separated list ("tcp://pc1:5556,tcp://pc2:5556"), blanks around each trimmed and
/// empty items skipped: every client's --frontend / --backend (and the config keys behind them) is such a
/// list, and one endpoint is the list of one.
std::vector<std::string> split_endpoints(std::string_view list);

/// Who sent a message and its number in that sender's sequence.
struct MessageKey {
  std::uint64_t source = 0;  // a hash of the topic (and the group of a group command)
  std::uint64_t seq = 0;     // the payload's own sequence (PROTOCOL.md: which field, per topic)
  bool operator==(const MessageKey&) const = default;
};

/// The key of a payload on `topic`, read in place without allocating and without the verifier (every read
/// is bounds-checked); nullopt for an unknown topic or a payload too short or malformed to read (the
/// decoder then refuses it as usual).
std::optional<MessageKey> message_key(std::string_view topic, Bytes payload);

/// Remembers the last kWindow sequence numbers of each of at most kSources sources, in a table allocated
/// once at construction: checking a message allocates nothing (the robot's hot path). A source beyond
/// kSources replaces the least recently heard one of its probe run (a duplicate of an evicted source may
/// then pass once: harmless, every reader already takes a repeated message as a no-op, PROTOCOL.md).
class DuplicateFilter {
 public:
  static constexpr std::size_t kSources = 512;
  // Copies arriving up to 64 messages of their source apart: 2 s of poses at 30 Hz, 0.6 s of a robot's states
  // at 100 Hz between the two brokers' copies.
  static constexpr std::size_t kWindow = 64;

  DuplicateFilter();
  /// True when `key` is among its source's last kWindow sequence numbers (a copy: drop it); otherwise
  /// remembers it and returns false. A seq seen longer ago (a restarted publisher counting from 0 again)
  /// is new.
  bool duplicate(const MessageKey& key);
  std::uint64_t dropped() const { return dropped_; }

 private:
  struct Source {
    std::uint64_t key = 0;
    std::uint64_t last_heard = 0;  // tick_ when it was last used; 0: free
    std::array<std::uint64_t, kWindow> seqs{};
    std::uint32_t count = 0;  // valid entries of seqs (up to kWindow)
    std::uint32_t next = 0;   // where the next seq goes
  };
  std::unique_ptr<std::array<Source, kSources>> table_;
  std::uint64_t tick_ = 0;
  std::uint64_t dropped_ = 0;
};

}  // namespace jetswarm::bus

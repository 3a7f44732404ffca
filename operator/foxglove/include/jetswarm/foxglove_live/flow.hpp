// How messages flow from the bus to swarm-foxglove's clients without the bus ever waiting on one:
// a rate limit per channel (at most max_hz, the newest message wins) and, per client, a bound on the
// bytes it has not yet taken (above it, that client's messages are skipped until it drains); and, the
// other way, a budget of the messages a client may send (past it, it is flooding and gets closed).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace jetswarm::foxglove_live {

/// One converted message waiting to go out.
struct Outgoing {
  std::size_t channel = 0;  // index into foxglove::channels()
  std::uint64_t log_time_ns = 0;
  std::string json;
};

/// At most `max_hz` messages a second per channel: a message offered sooner after the channel's last
/// one waits, and a newer one on the same channel replaces it (the newest wins); it goes out as soon
/// as its channel's interval has passed. Not thread-safe (the bus thread owns it).
class Throttle {
 public:
  Throttle(std::size_t n_channels, double max_hz);
  /// Keeps `m` as its channel's pending message (replacing an older pending one, counted in replaced()).
  void offer(Outgoing m);
  /// The pending messages whose channel may send at `now_s` (monotonic seconds); each channel's
  /// interval restarts at now_s.
  std::vector<Outgoing> due(double now_s);
  /// When the earliest pending message becomes due; nullopt when none is pending.
  std::optional<double> next_due_s() const;
  std::uint64_t replaced() const { return replaced_; }

 private:
  struct Slot {
    std::optional<Outgoing> pending;
    std::optional<double> last_sent_s;
  };
  std::vector<Slot> slots_;
  double interval_s_;
  std::uint64_t replaced_ = 0;
};

/// Per client: a message goes to it only while the bytes it has not yet taken (queued in the server
/// but not written to its socket) are at most `max_buffered_bytes`; otherwise it is skipped for that
/// client (the channel's next message is newer anyway). Counts both.
class SendGate {
 public:
  explicit SendGate(std::size_t max_buffered_bytes) : max_(max_buffered_bytes) {}
  /// True when a message may be queued for a client with `buffered_bytes` unsent.
  bool admit(std::size_t buffered_bytes) {
    const bool ok = buffered_bytes <= max_;
    ++(ok ? sent_ : skipped_);
    return ok;
  }
  std::uint64_t sent() const { return sent_; }
  std::uint64_t skipped() const { return skipped_; }

 private:
  std::size_t max_;
  std::uint64_t sent_ = 0;
  std::uint64_t skipped_ = 0;
};

/// Per client, what it sends: at most `burst` messages at once and `per_s` a second after that (a
/// token bucket). Every message costs the server work, and most cost a reply (a status, a pong) queued
/// for a client that may not read, so a client past the budget is flooding and is closed. Time is
/// passed in (monotonic seconds).
class MessageBudget {
 public:
  MessageBudget(double per_s, double burst) : per_s_(per_s), burst_(burst), tokens_(burst) {}
  /// Takes one message sent at `now_s`; false when none is left (the client is over its budget).
  bool take(double now_s);

 private:
  double per_s_;
  double burst_;
  double tokens_;
  std::optional<double> last_s_;
};

/// At most one log line per `period_s` (many clients may flood at once); says how many were held back.
class LogLimit {
 public:
  explicit LogLimit(double period_s = 1.0) : period_s_(period_s) {}
  /// True when a line may be logged at `now_s`; `held_back` is then the number not logged since the last.
  bool allow(double now_s, std::uint64_t& held_back);

 private:
  double period_s_;
  std::optional<double> last_s_;
  std::uint64_t held_ = 0;
};

}  // namespace jetswarm::foxglove_live

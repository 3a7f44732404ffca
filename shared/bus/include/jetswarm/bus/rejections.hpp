// Counting and logging rejected messages: one counter per reason, at most one log line per reason
// per period, so a flood of bad input is visible without drowning the log.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::bus {

class RejectionLog {
 public:
  /// `owner` prefixes the log lines (e.g. "swarm-fw subscriber").
  explicit RejectionLog(std::string owner = "bus", std::chrono::milliseconds log_period = std::chrono::seconds(1));

  /// Counts the rejection and logs a warning unless one for the same reason was logged within the
  /// period; the next line says how many were suppressed.
  void record(std::string_view topic, const DecodeError& error);

  std::uint64_t count(RejectReason reason) const { return counts_[static_cast<std::size_t>(reason)]; }
  std::uint64_t total() const;

 private:
  std::string owner_;
  std::chrono::milliseconds period_;
  std::array<std::uint64_t, kRejectReasonCount> counts_{};
  std::array<std::uint64_t, kRejectReasonCount> suppressed_{};
  std::array<std::chrono::steady_clock::time_point, kRejectReasonCount> last_logged_{};
};

}  // namespace jetswarm::bus

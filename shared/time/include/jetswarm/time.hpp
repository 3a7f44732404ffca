// The one monotonic clock of jetswarm's processes: every stamp a process puts on the bus (capture_time_s,
// stamp_s) and every timeout it measures. On Linux std::chrono::steady_clock is CLOCK_MONOTONIC, which
// all processes on one host share.
#pragma once

#include <chrono>
#include <cstdint>

namespace jetswarm {

/// Seconds on the monotonic clock: comparable between processes on one host, never steps.
inline double monotonic_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Nanoseconds on the same clock (for what must fit an atomic integer, e.g. a heartbeat).
inline std::int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace jetswarm

// systemd's notify protocol without libsystemd (a static binary cannot use it): one datagram to the
// AF_UNIX socket named by $NOTIFY_SOCKET. For swarm-fw.service's Type=notify and WatchdogSec.
#pragma once

#include <chrono>
#include <optional>
#include <string_view>

namespace jetswarm::fw {

/// Sends `state` ("READY=1", "WATCHDOG=1", "STOPPING=1", "STATUS=...") when $NOTIFY_SOCKET is set.
/// Returns false when it is not set or the send failed; never throws, safe to call every cycle.
bool sd_notify(std::string_view state);

/// The watchdog period systemd expects ($WATCHDOG_USEC, for this process when $WATCHDOG_PID is unset or
/// ours); nullopt when no watchdog is configured. Send WATCHDOG=1 at least every half of it.
std::optional<std::chrono::microseconds> sd_watchdog_period();

}  // namespace jetswarm::fw

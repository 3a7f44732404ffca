// SIGINT and SIGTERM set one process-wide flag; loops poll it and stop (the motors, the file, the
// server) themselves: the handler only stores to a lock-free std::atomic<bool>, which is async-signal-safe.
#pragma once

#include <atomic>

namespace jetswarm {

/// Installs the handlers for SIGINT and SIGTERM (idempotent). No SA_RESTART: an interrupted wait ends
/// early (EINTR) so that its loop sees the flag at once.
void install_stop_signal_handlers();
/// The flag the handlers set: for loops that take a std::atomic<bool>& (the broker, the recorder).
std::atomic<bool>& stop_flag();
/// True once SIGINT or SIGTERM arrived (or request_stop was called).
bool stop_requested();
void request_stop();
void clear_stop_request();

}  // namespace jetswarm

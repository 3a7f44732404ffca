// SIGINT / SIGTERM set a flag; loops poll it and stop the motors themselves (nothing unsafe in a handler).
#pragma once

namespace jetswarm::fw {

/// Installs the handlers (idempotent). Interrupted system calls are not restarted, so waits end early.
void install_stop_signal_handlers();
/// True once SIGINT or SIGTERM arrived (or request_stop was called).
bool stop_requested();
void request_stop();
void clear_stop_request();

}  // namespace jetswarm::fw

// The --listen address of the operator's servers (swarm-dashboard, swarm-foxglove).
#pragma once

#include <csignal>
#include <functional>
#include <optional>
#include <string>

namespace jetswarm::dashboard {

struct ListenAddress {
  std::string host;
  int port = 0;
};

/// HOST:PORT, [v6]:PORT, or :PORT (loopback); nothing for text without a port in 0..65535.
std::optional<ListenAddress> parse_listen(const std::string& text);

/// 127.0.0.1, localhost or ::1: where the servers listen unless told otherwise.
bool is_loopback_host(const std::string& host);

/// "SCHEME://HOST:PORT/", a v6 host in brackets: the `url ...` line a server prints when it listens.
std::string server_url(const std::string& scheme, const std::string& host, int port);

/// Blocks SIGINT and SIGTERM in this thread and in every thread started after (so serve_until_signal's
/// thread takes them) and ignores SIGPIPE (a client gone mid-write is an error, not the end). Call it
/// before the server starts its threads.
sigset_t block_stop_signals();

/// Runs `wait` (a server's until-stopped wait) while a thread of its own waits for the first of
/// `signals` and calls `on_signal(signal)`, which must make `wait` return; joins that thread.
void serve_until_signal(const sigset_t& signals, const std::function<void(int)>& on_signal,
                        const std::function<void()>& wait);

}  // namespace jetswarm::dashboard

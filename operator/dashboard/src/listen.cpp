#include "jetswarm/dashboard/listen.hpp"

#include <pthread.h>

#include <exception>
#include <thread>

namespace jetswarm::dashboard {

std::optional<ListenAddress> parse_listen(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return std::nullopt;
  ListenAddress a;
  a.host = text.substr(0, colon);
  if (a.host.size() >= 2 && a.host.front() == '[' && a.host.back() == ']') a.host = a.host.substr(1, a.host.size() - 2);
  if (a.host.empty()) a.host = "127.0.0.1";
  try {
    std::size_t used = 0;
    a.port = std::stoi(text.substr(colon + 1), &used);
    if (used == text.size() - colon - 1 && a.port >= 0 && a.port <= 65535) return a;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

bool is_loopback_host(const std::string& host) { return host == "127.0.0.1" || host == "localhost" || host == "::1"; }

std::string server_url(const std::string& scheme, const std::string& host, int port) {
  const bool v6 = host.find(':') != std::string::npos;
  return scheme + "://" + (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port) + "/";
}

sigset_t block_stop_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
  return signals;
}

void serve_until_signal(const sigset_t& signals, const std::function<void(int)>& on_signal,
                        const std::function<void()>& wait) {
  std::thread signal_thread([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    on_signal(sig);
  });
  wait();
  signal_thread.join();
}

}  // namespace jetswarm::dashboard

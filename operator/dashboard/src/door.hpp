// The dashboard's door: one thread accepts every connection at once and holds the ones that have sent
// nothing yet in an epoll set, with no thread each. A connection gets a thread only when its first
// bytes arrive, and an e-stop request goes to a lane of its own, so neither idle connections nor the
// threads made for busy ones can queue the e-stop (httplib's accept loop made a thread per connection
// before taking the next: an e-stop behind a burst of 500 waited about 1 s on a loaded machine).
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <unordered_map>

#include "jetswarm/result.hpp"

namespace jetswarm::dashboard {

struct DoorOptions {
  std::string host;
  int port = 0;                        // 0: any free port
  std::size_t max_connections = 1024;  // open at once, silent or served
  double silent_timeout_s = 2.0;       // a connection that sends nothing for this long is closed
};

class Door {
 public:
  /// Takes the connection (its descriptor); closes it when done and then calls Door::closed().
  using Handoff = std::function<void(int fd)>;

  /// Binds and listens (the backlog room for max_connections). The error names the address.
  static jetswarm::Result<std::unique_ptr<Door>> open(const DoorOptions& options);
  ~Door();
  Door(const Door&) = delete;
  Door& operator=(const Door&) = delete;

  int port() const { return port_; }
  /// Until stop(): hands each connection, once its first bytes are in, to `estop` when they begin
  /// "POST /api/estop", to `other` otherwise.
  void run(const Handoff& estop, const Handoff& other);
  /// From any thread.
  void stop();
  /// A handed-off connection was closed (it no longer counts against max_connections).
  void closed() { handed_off_.fetch_sub(1); }

 private:
  Door(DoorOptions options, int listen_fd, int epoll_fd, int wake_fd, int port);
  bool accept_one(double now_s);
  void admit(int fd, double now_s);
  void on_readable(int fd, const Handoff& estop, const Handoff& other);
  void close_silent_since(double before_s);
  bool evict_oldest();
  void forget(int fd);

  const DoorOptions options_;
  const int listen_fd_;
  const int epoll_fd_;
  const int wake_fd_;
  const int port_;
  std::unordered_map<int, double> silent_;  // descriptor -> accepted at (monotonic s)
  std::atomic<std::size_t> handed_off_{0};
  double next_refusal_log_s_ = 0.0;
  std::size_t refused_ = 0;
};

}  // namespace jetswarm::dashboard

#include "door.hpp"

#include <netdb.h>
#include <spdlog/spdlog.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <climits>
#include <cstring>
#include <string_view>
#include <thread>

#include "jetswarm/time.hpp"

namespace jetswarm::dashboard {

namespace {

constexpr double kScanPeriod_s = 0.1;  // how often silent connections are checked for their timeout

bool watch(int epoll_fd, int fd) {
  epoll_event e{};
  e.events = EPOLLIN | EPOLLRDHUP;
  e.data.fd = fd;
  return epoll_ctl(epoll_fd, EPOLL_CTL_ADD, fd, &e) == 0;
}

// A listening socket on host:port, or -1 (the first address getaddrinfo gives that binds).
int listen_on(const std::string& host, int port, int backlog) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &found) != 0) return -1;
  int fd = -1;
  for (const addrinfo* a = found; a && fd < 0; a = a->ai_next) {
    fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
    if (fd < 0) continue;
    const int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);  // a restart binds while old ones linger
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || listen(fd, backlog) != 0) {
      close(fd);
      fd = -1;
    }
  }
  freeaddrinfo(found);
  return fd;
}

int bound_port(int fd) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) return -1;
  char serv[NI_MAXSERV];
  if (getnameinfo(reinterpret_cast<sockaddr*>(&a), len, nullptr, 0, serv, sizeof serv, NI_NUMERICSERV) != 0) return -1;
  return std::atoi(serv);
}

// Whether a connection's first bytes begin an e-stop request. A request line split before its 16th
// byte (no browser or client sends one) is not recognised: it goes the ordinary way, which sends the
// e-stop too, only without the lane.
bool starts_estop(std::string_view first) {
  constexpr std::string_view kLine = "POST /api/estop";
  return first.size() > kLine.size() && first.starts_with(kLine) &&
         (first[kLine.size()] == ' ' || first[kLine.size()] == '?');
}

}  // namespace

jetswarm::Result<std::unique_ptr<Door>> Door::open(const DoorOptions& options) {
  using R = jetswarm::Result<std::unique_ptr<Door>>;
  const std::string where = options.host + ":" + (options.port == 0 ? "(any port)" : std::to_string(options.port));
  const int backlog = static_cast<int>(std::min<std::size_t>(options.max_connections, INT_MAX));
  const int listen_fd = listen_on(options.host, options.port, backlog);
  if (listen_fd < 0)
    return R::failure("cannot listen on " + where + " (address in use, or not an address of this host)");
  const int epoll_fd = epoll_create1(EPOLL_CLOEXEC);
  const int wake_fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (epoll_fd < 0 || wake_fd < 0 || !watch(epoll_fd, listen_fd) || !watch(epoll_fd, wake_fd)) {
    for (int fd : {listen_fd, epoll_fd, wake_fd})
      if (fd >= 0) close(fd);
    return R::failure("cannot watch the connections on " + where + ": " + std::strerror(errno));
  }
  return std::unique_ptr<Door>(new Door(options, listen_fd, epoll_fd, wake_fd, bound_port(listen_fd)));
}

Door::Door(DoorOptions options, int listen_fd, int epoll_fd, int wake_fd, int port)
    : options_(std::move(options)), listen_fd_(listen_fd), epoll_fd_(epoll_fd), wake_fd_(wake_fd), port_(port) {}

Door::~Door() {
  for (const auto& [fd, since_s] : silent_) close(fd);
  for (int fd : {listen_fd_, epoll_fd_, wake_fd_}) close(fd);
}

void Door::stop() {
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto n = write(wake_fd_, &one, sizeof one);
}

void Door::run(const Handoff& estop, const Handoff& other) {
  std::array<epoll_event, 256> events;
  double next_scan_s = 0.0;
  for (;;) {
    const int n =
        epoll_wait(epoll_fd_, events.data(), static_cast<int>(events.size()), static_cast<int>(kScanPeriod_s * 1000.0));
    const double now_s = monotonic_s();
    for (int i = 0; i < n; ++i) {
      const int fd = events[static_cast<std::size_t>(i)].data.fd;
      if (fd == wake_fd_) return;
      if (fd == listen_fd_) {
        while (accept_one(now_s)) {
        }
      } else {
        on_readable(fd, estop, other);
      }
    }
    if (now_s >= next_scan_s) {
      close_silent_since(now_s - options_.silent_timeout_s);
      next_scan_s = now_s + kScanPeriod_s;
    }
  }
}

// One pending connection accepted and admitted; false when none is left (or none can be taken now).
bool Door::accept_one(double now_s) {
  const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
  if (fd >= 0) {
    admit(fd, now_s);
    return true;
  }
  if (errno == EINTR || errno == ECONNABORTED) return true;
  // Out of descriptors: the longest-silent connection makes room, or the next one waits in the backlog.
  if (errno == EMFILE || errno == ENFILE) {
    if (evict_oldest()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));  // not a hot loop while every one is served
  }
  return false;
}

void Door::admit(int fd, double now_s) {
  // At the cap the longest-silent connection is closed to make room: an idle crowd never keeps out
  // the next request (an e-stop among them). Only when every connection is being served is one refused.
  if (silent_.size() + handed_off_.load() >= options_.max_connections && !evict_oldest()) {
    close(fd);
    ++refused_;
    if (now_s >= next_refusal_log_s_) {
      spdlog::warn("{} connections refused: {} open and being served (--max-connections)", refused_,
                   options_.max_connections);
      next_refusal_log_s_ = now_s + 1.0;
      refused_ = 0;
    }
    return;
  }
  if (!watch(epoll_fd_, fd)) {
    close(fd);
    return;
  }
  silent_.emplace(fd, now_s);
}

void Door::on_readable(int fd, const Handoff& estop, const Handoff& other) {
  char first[16];
  const ssize_t n = recv(fd, first, sizeof first, MSG_PEEK | MSG_DONTWAIT);
  if (n < 0 && (errno == EAGAIN || errno == EINTR)) return;  // woken for nothing: still silent
  forget(fd);
  if (n <= 0) {  // closed by the client (or an error) before it asked for anything
    close(fd);
    return;
  }
  handed_off_.fetch_add(1);
  const bool is_estop = starts_estop(std::string_view(first, static_cast<std::size_t>(n)));
  (is_estop ? estop : other)(fd);
}

void Door::close_silent_since(double before_s) {
  for (auto it = silent_.begin(); it != silent_.end();) {
    if (it->second >= before_s) {
      ++it;
      continue;
    }
    epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, it->first, nullptr);
    close(it->first);
    it = silent_.erase(it);
  }
}

bool Door::evict_oldest() {
  if (silent_.empty()) return false;
  auto oldest = silent_.begin();
  for (auto it = silent_.begin(); it != silent_.end(); ++it)
    if (it->second < oldest->second) oldest = it;
  const int fd = oldest->first;
  forget(fd);
  close(fd);
  return true;
}

void Door::forget(int fd) {
  epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, fd, nullptr);
  silent_.erase(fd);
}

}  // namespace jetswarm::dashboard

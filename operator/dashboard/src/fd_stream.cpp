#include "fd_stream.hpp"

#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace jetswarm::dashboard {

namespace {

void name_of(const sockaddr_storage& a, socklen_t len, std::string& ip, int& port) {
  char host[NI_MAXHOST];
  char serv[NI_MAXSERV];
  if (getnameinfo(reinterpret_cast<const sockaddr*>(&a), len, host, sizeof host, serv, sizeof serv,
                  NI_NUMERICHOST | NI_NUMERICSERV) != 0)
    return;
  ip = host;
  port = std::atoi(serv);
}

}  // namespace

bool FdStream::wait_for(short events, int timeout_ms) const {
  pollfd p{fd_, events, 0};
  for (;;) {
    const int n = poll(&p, 1, timeout_ms);
    if (n < 0 && errno == EINTR) continue;
    return n > 0 && (p.revents & (events | POLLHUP)) != 0 && (p.revents & POLLNVAL) == 0;
  }
}

bool FdStream::is_readable() const { return buf_at_ < buf_end_ || wait_for(POLLIN, read_timeout_ms_); }

bool FdStream::is_writable() const { return wait_for(POLLOUT, write_timeout_ms_); }

ssize_t FdStream::read(char* ptr, size_t size) {
  while (buf_at_ == buf_end_) {
    if (!wait_for(POLLIN, read_timeout_ms_)) return -1;
    const ssize_t n = recv(fd_, buf_, sizeof buf_, MSG_DONTWAIT);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;  // woken for nothing: wait again
    if (n <= 0) return n;
    buf_at_ = 0;
    buf_end_ = static_cast<size_t>(n);
  }
  const size_t n = std::min(size, buf_end_ - buf_at_);
  std::memcpy(ptr, buf_ + buf_at_, n);
  buf_at_ += n;
  return static_cast<ssize_t>(n);
}

ssize_t FdStream::write(const char* ptr, size_t size) {
  for (;;) {
    if (!is_writable()) return -1;
    const ssize_t n = send(fd_, ptr, size, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;  // the buffer filled again: wait
    return n;                                                    // httplib writes the rest of a partial write
  }
}

void FdStream::get_remote_ip_and_port(std::string& ip, int& port) const {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if (getpeername(fd_, reinterpret_cast<sockaddr*>(&a), &len) == 0) name_of(a, len, ip, port);
}

void FdStream::get_local_ip_and_port(std::string& ip, int& port) const {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if (getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) == 0) name_of(a, len, ip, port);
}

}  // namespace jetswarm::dashboard

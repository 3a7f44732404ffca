// httplib's Stream over a connected socket we accepted ourselves (the door), so that httplib parses and
// routes requests on connections it never accepted. Every wait is bounded by the timeouts.
#pragma once

#include <httplib.h>

#include <chrono>
#include <string>

namespace jetswarm::dashboard {

class FdStream : public httplib::Stream {
 public:
  FdStream(int fd, std::chrono::milliseconds read_timeout, std::chrono::milliseconds write_timeout)
      : fd_(fd),
        read_timeout_ms_(static_cast<int>(read_timeout.count())),
        write_timeout_ms_(static_cast<int>(write_timeout.count())) {}

  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* ptr, size_t size) override;
  ssize_t write(const char* ptr, size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override;
  void get_local_ip_and_port(std::string& ip, int& port) const override;
  socket_t socket() const override { return fd_; }

 private:
  bool wait_for(short events, int timeout_ms) const;

  int fd_;
  int read_timeout_ms_;
  int write_timeout_ms_;
  // Read ahead: httplib reads a request's line and headers a byte at a time.
  char buf_[4096];
  size_t buf_at_ = 0;
  size_t buf_end_ = 0;
};

}  // namespace jetswarm::dashboard

// sd_notify: the datagram systemd's Type=notify and WatchdogSec expect, on a socket of our own.
#include <doctest/doctest.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>

#include "jetswarm/fw/sd_notify.hpp"

using namespace jetswarm::fw;

TEST_CASE("sd_notify sends the state as one datagram to $NOTIFY_SOCKET") {
  char dir[] = "/tmp/jetswarm-notify-XXXXXX";
  REQUIRE(mkdtemp(dir) != nullptr);
  const std::string path = std::string(dir) + "/notify";
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof addr.sun_path - 1);
  REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0);
  timeval timeout{2, 0};  // every receive in a test has a timeout
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);

  ::setenv("NOTIFY_SOCKET", path.c_str(), 1);
  CHECK(sd_notify("READY=1"));
  char buf[64] = {};
  const ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
  CHECK(std::string(buf, n > 0 ? static_cast<std::size_t>(n) : 0) == "READY=1");
  ::unsetenv("NOTIFY_SOCKET");
  ::close(fd);
  ::unlink(path.c_str());
  ::rmdir(dir);
}

TEST_CASE("without $NOTIFY_SOCKET sd_notify does nothing and says so") {
  ::unsetenv("NOTIFY_SOCKET");
  CHECK_FALSE(sd_notify("WATCHDOG=1"));
}

TEST_CASE("the watchdog period comes from $WATCHDOG_USEC for this process") {
  ::setenv("WATCHDOG_USEC", "2000000", 1);
  ::unsetenv("WATCHDOG_PID");
  CHECK(sd_watchdog_period() == std::chrono::microseconds(2000000));
  ::setenv("WATCHDOG_PID", std::to_string(getpid() + 1).c_str(), 1);
  CHECK_FALSE(sd_watchdog_period().has_value());
  ::unsetenv("WATCHDOG_PID");
  ::unsetenv("WATCHDOG_USEC");
  CHECK_FALSE(sd_watchdog_period().has_value());
}

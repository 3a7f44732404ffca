// The --listen address of the operator's servers (swarm-dashboard, swarm-foxglove).
#pragma once

#include <optional>
#include <string>

namespace jetswarm::dashboard {

struct ListenAddress {
  std::string host;
  int port = 0;
};

/// HOST:PORT, [v6]:PORT, or :PORT (loopback); nothing for text without a port in 0..65535.
std::optional<ListenAddress> parse_listen(const std::string& text);

}  // namespace jetswarm::dashboard

#include "jetswarm/fw/static_endpoint.hpp"

#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <strings.h>

#include <fstream>
#include <sstream>

#include "jetswarm/bus/duplicates.hpp"

// Defined by the linker only in dynamically linked programs (weak: null in a static one).
extern "C" {
extern const char _DYNAMIC[] __attribute__((weak));
}

namespace jetswarm::fw {

namespace {
bool is_ip(const std::string& host) {
  unsigned char buf[16];
  return inet_pton(AF_INET, host.c_str(), buf) == 1 || inet_pton(AF_INET6, host.c_str(), buf) == 1;
}
}  // namespace

bool statically_linked() { return _DYNAMIC == nullptr; }

jetswarm::Result<std::string> resolve_endpoint_host(std::string_view endpoint, const std::string& hosts_file) {
  using R = jetswarm::Result<std::string>;
  constexpr std::string_view scheme = "tcp://";
  if (endpoint.substr(0, scheme.size()) != scheme) return std::string(endpoint);
  const std::string_view rest = endpoint.substr(scheme.size());
  // tcp://[v6]:port and tcp://source;host:port are left to ZeroMQ (numeric by construction here).
  if (rest.empty() || rest.front() == '[' || rest.find(';') != std::string_view::npos) return std::string(endpoint);
  const auto colon = rest.rfind(':');
  if (colon == std::string_view::npos) return std::string(endpoint);
  const std::string host(rest.substr(0, colon));
  const std::string_view port = rest.substr(colon);  // ":5556"
  if (host == "*" || is_ip(host)) return std::string(endpoint);

  std::ifstream in(hosts_file);
  std::string v4;
  std::string v6;
  std::string line;
  while (in && std::getline(in, line) && v4.empty()) {
    line = line.substr(0, line.find('#'));
    std::istringstream fields(line);
    std::string address;
    std::string name;
    if (!(fields >> address)) continue;
    while (fields >> name) {
      if (strcasecmp(name.c_str(), host.c_str()) != 0) continue;
      unsigned char buf[16];
      if (inet_pton(AF_INET, address.c_str(), buf) == 1) {
        v4 = address;
      } else if (v6.empty() && inet_pton(AF_INET6, address.c_str(), buf) == 1) {
        v6 = address;
      }
      break;
    }
  }
  // ZeroMQ sockets here are IPv4 unless ZMQ_IPV6 is set: prefer the IPv4 line.
  if (!v4.empty()) return std::string(scheme) + v4 + std::string(port);
  if (!v6.empty()) return std::string(scheme) + "[" + v6 + "]" + std::string(port);
  return R::failure("broker host '" + host + "' (" + std::string(endpoint) + ") is not in " + hosts_file +
                    ": this swarm-fw is statically linked (the Jetson build) and cannot use DNS or mDNS (no NSS "
                    "modules in a static binary); put the broker's IP address in [bus] frontend/backend, or add a "
                    "line '<IP> " +
                    host + "' to " + hosts_file + " (docs/DEPLOY.md)");
}

bool resolve_static_endpoints(RunConfig& config) {
  if (!statically_linked()) return true;
  for (std::string* endpoint : {&config.frontend, &config.backend, &config.wheels_endpoint}) {
    if (endpoint->empty()) continue;
    std::string list;  // several brokers: each endpoint of the list resolved
    for (const auto& one : bus::split_endpoints(*endpoint)) {
      auto resolved = resolve_endpoint_host(one);
      if (!resolved) {
        spdlog::error("{}", resolved.error().message);
        return false;
      }
      list += (list.empty() ? "" : ",") + resolved.value();
    }
    *endpoint = list;
  }
  return true;
}

}  // namespace jetswarm::fw

#include "jetswarm/bus/endpoint.hpp"

#include <algorithm>

#include "jetswarm/bus/duplicates.hpp"

namespace jetswarm::bus {

namespace {

bool is_port(std::string_view p) {
  if (p.empty() || p.size() > 5 || !std::all_of(p.begin(), p.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return false;
  const int port = std::stoi(std::string(p));
  return port >= 1 && port <= 65535;
}

bool is_endpoint(std::string_view e) {
  for (const std::string_view scheme : {"ipc://", "inproc://"})
    if (e.starts_with(scheme)) return e.size() > scheme.size();
  if (!e.starts_with("tcp://")) return false;
  const std::string_view rest = e.substr(6);
  const auto colon = rest.rfind(':');
  return colon != std::string_view::npos && colon > 0 && is_port(rest.substr(colon + 1));
}

}  // namespace

std::optional<std::string> refuse_endpoints(std::string_view list) {
  const auto endpoints = split_endpoints(list);
  if (endpoints.empty()) return "no endpoint given: expected tcp://HOST:PORT, e.g. tcp://192.168.1.10:5555";
  for (const auto& e : endpoints)
    if (!is_endpoint(e))
      return "'" + e + "' is not an endpoint: expected tcp://HOST:PORT, e.g. tcp://192.168.1.10:5555 (several " +
             "brokers: a comma-separated list)";
  return std::nullopt;
}

}  // namespace jetswarm::bus

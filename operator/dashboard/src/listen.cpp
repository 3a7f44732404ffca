#include "jetswarm/dashboard/listen.hpp"

#include <exception>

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

}  // namespace jetswarm::dashboard

#include "jetswarm/dashboard/access.hpp"

#include <cctype>
#include <fstream>

namespace jetswarm::dashboard {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front())) != 0) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back())) != 0) s.remove_suffix(1);
  return s;
}

// Constant time in the presented token's content (its length leaks, which a long random token makes moot).
bool equal_constant_time(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff = static_cast<unsigned char>(diff | (static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(b[i])));
  return diff == 0;
}

}  // namespace

std::string presented_token(std::string_view authorization_header, std::string_view token_query, Endpoint endpoint) {
  constexpr std::string_view kBearer = "Bearer ";
  const std::string_view h = trim(authorization_header);
  if (h.size() > kBearer.size() && h.substr(0, kBearer.size()) == kBearer)
    return std::string(trim(h.substr(kBearer.size())));
  if (endpoint != Endpoint::watch) return {};
  return std::string(trim(token_query));
}

bool allowed(const AccessPolicy& policy, Endpoint endpoint, std::string_view presented) {
  if (!policy.token) return true;
  switch (endpoint) {
    case Endpoint::asset:
    case Endpoint::estop: return true;
    case Endpoint::watch:
      if (!policy.protect_watch) return true;
      break;
    case Endpoint::command: break;
  }
  return !presented.empty() && equal_constant_time(presented, *policy.token);
}

jetswarm::Result<std::string> check_token(std::string token, std::string_view source) {
  using R = jetswarm::Result<std::string>;
  const std::string t(trim(token));
  if (t.empty()) return R::failure(std::string(source) + ": the token is empty");
  if (t.size() < 8) return R::failure(std::string(source) + ": the token is shorter than 8 characters");
  for (char c : t)
    if (std::isprint(static_cast<unsigned char>(c)) == 0 || c == ' ')
      return R::failure(std::string(source) + ": the token must be printable ASCII without spaces");
  return t;
}

jetswarm::Result<std::string> read_token_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) return jetswarm::Result<std::string>::failure("token file '" + path + "' cannot be read");
  std::string line;
  std::getline(in, line);
  return check_token(line, "token file '" + path + "'");
}

jetswarm::Result<std::optional<std::string>> choose_token(const std::string& token_file, bool token_given,
                                                          const std::string& token, bool no_token) {
  using R = jetswarm::Result<std::optional<std::string>>;
  if (!token_file.empty()) {
    auto t = read_token_file(token_file);
    if (!t) return R::failure(t.error());
    return std::optional<std::string>(t.value());
  }
  if (token_given) {
    auto t = check_token(token, "--token");
    if (!t) return R::failure(t.error());
    return std::optional<std::string>(t.value());
  }
  if (!no_token) return R::failure("give --token-file FILE (or --token, or --no-token on a bench)");
  return std::optional<std::string>();
}

}  // namespace jetswarm::dashboard

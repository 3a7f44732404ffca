// Who may do what: the access token and the rules for each kind of endpoint (swarm-dashboard's, and
// swarm-foxglove's, whose connections are all `watch`).
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "jetswarm/result.hpp"

namespace jetswarm::dashboard {

enum class Endpoint {
  asset,    // the page, its script and style: no data in them
  watch,    // the live stream and the state snapshot
  command,  // formation, goal, path, params, resume
  estop,    // anyone who can open the page may stop the robots
};

struct AccessPolicy {
  std::optional<std::string> token;  // nullopt: every endpoint open (--no-token, a bench only)
  bool protect_watch = false;        // the stream and state need the token too
};

/// The token a request to `endpoint` presented: "Authorization: Bearer <t>", or the query parameter
/// `token` for the read-only watch endpoints only (EventSource cannot set headers). A command never
/// takes it from the URL: a cross-origin form can POST to any URL without a preflight, but cannot set
/// the header. Empty when none.
std::string presented_token(std::string_view authorization_header, std::string_view token_query, Endpoint endpoint);

/// True when `presented` may use `endpoint` under `policy`. Compares in constant time.
bool allowed(const AccessPolicy& policy, Endpoint endpoint, std::string_view presented);

/// Reads a token file: its first line without surrounding whitespace. Refuses a missing or
/// unreadable file, an empty token and one shorter than 8 characters, naming the file.
jetswarm::Result<std::string> read_token_file(const std::string& path);

/// Checks a token given on the command line (same rules as a file's).
jetswarm::Result<std::string> check_token(std::string token, std::string_view source);

/// The token an operator's server runs with, from its options: --token-file's (when given), else
/// --token's (when `token_given`), else none when `no_token`; refuses having chosen none of them.
jetswarm::Result<std::optional<std::string>> choose_token(const std::string& token_file, bool token_given,
                                                          const std::string& token, bool no_token);

}  // namespace jetswarm::dashboard

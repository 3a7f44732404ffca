// The Foxglove WebSocket protocol (subprotocol foxglove.websocket.v1) as swarm-foxglove speaks it:
// serverInfo and advertise on connect, the client's subscribe and unsubscribe, messageData frames.
// Pure functions and a per-client subscription table, testable without a socket.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/foxglove/convert.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::foxglove_live {

inline constexpr std::string_view kSubprotocol = "foxglove.websocket.v1";
inline constexpr std::uint8_t kMessageDataOpcode = 0x01;
/// messageData's header: opcode (1 byte), subscription id (u32 LE), log time (u64 LE, ns).
inline constexpr std::size_t kMessageDataHeaderBytes = 1 + 4 + 8;

/// The largest message a client may send: its ops (subscribe, unsubscribe) are tiny; a longer one is
/// refused by the transport before it is read (close 1009).
inline constexpr std::size_t kMaxClientMessageBytes = 64 * 1024;
/// The deepest JSON nesting of a client's message (a subscribe is 3 deep); a deeper one is refused
/// before it is parsed, as nlohmann::json builds a node per level (a 20 MB run of '[' was 1.5 GB).
inline constexpr int kMaxClientJsonDepth = 16;
/// The WebSocket close code for a client that breaks a limit (RFC 6455 7.4.1, policy violation).
inline constexpr int kClosePolicyViolation = 1008;

/// The advertised id of channels()[index] (ids start at 1).
constexpr std::uint32_t channel_id(std::size_t index) { return static_cast<std::uint32_t>(index + 1); }

/// {"op":"serverInfo",...}: no optional capability (the server only streams).
std::string server_info_json(std::string_view name, std::string_view session_id);
/// {"op":"advertise","channels":[...]}: each channel JSON-encoded with its JSON Schema.
std::string advertise_json(std::span<const foxglove::Channel> channels);
/// {"op":"status","level":L,"message":M}: 0 info, 1 warning, 2 error.
std::string status_json(int level, std::string_view message);
/// One messageData frame (binary): header then `payload`.
std::string message_data(std::uint32_t subscription_id, std::uint64_t log_time_ns, std::string_view payload);

/// The value of `key` in a request target's query ("/?token=a%2Bb" -> "a+b" for "token"), percent-decoded;
/// "" when absent.
std::string query_parameter(std::string_view resource, std::string_view key);

struct Subscribe {
  std::uint32_t id = 0;
  std::uint32_t channel_id = 0;
};

/// A text frame from a client: subscribe, unsubscribe, or another op (ignored with a status).
struct ClientOp {
  std::string op;
  std::vector<Subscribe> subscribe;        // op == "subscribe"
  std::vector<std::uint32_t> unsubscribe;  // op == "unsubscribe"
};
/// True when `text`'s arrays and objects (outside its strings) nest deeper than `max_depth`; stops
/// reading at the first level past it.
bool nested_deeper_than(std::string_view text, int max_depth);
/// Parses a client's text frame; an error names what is wrong (not JSON, no "op", bad fields). One
/// that nests deeper than kMaxClientJsonDepth is not parsed, and its error's code is
/// kClosePolicyViolation: no Foxglove client sends it, so the server closes that client.
jetswarm::Result<ClientOp> parse_client_op(std::string_view text);

/// One client's subscriptions: its ids to the channel indexes (into foxglove::channels()).
class Subscriptions {
 public:
  /// Adds `s`; refuses an id in use, an unknown channel and a second subscription to one channel
  /// (the spec allows one per channel), naming them.
  jetswarm::Result<> add(const Subscribe& s, std::size_t n_channels);
  /// Removes subscription `id` (an unknown id is refused).
  jetswarm::Result<> remove(std::uint32_t id);
  /// The subscription id on channel `index`, if any.
  const std::uint32_t* on_channel(std::size_t index) const;
  std::size_t size() const { return by_id_.size(); }

 private:
  std::map<std::uint32_t, std::size_t> by_id_;       // subscription id -> channel index
  std::map<std::size_t, std::uint32_t> by_channel_;  // channel index -> subscription id
};

}  // namespace jetswarm::foxglove_live

#include "jetswarm/foxglove_live/protocol.hpp"

#include <nlohmann/json.hpp>

namespace jetswarm::foxglove_live {

using nlohmann::json;

std::string server_info_json(std::string_view name, std::string_view session_id) {
  return json{{"op", "serverInfo"},
              {"name", name},
              {"capabilities", json::array()},
              {"supportedEncodings", json::array()},
              {"metadata", json::object()},
              {"sessionId", session_id}}
      .dump();
}

std::string advertise_json(std::span<const foxglove::Channel> channels) {
  json list = json::array();
  for (std::size_t i = 0; i < channels.size(); ++i)
    list.push_back({{"id", channel_id(i)},
                    {"topic", channels[i].topic},
                    {"encoding", "json"},
                    {"schemaName", channels[i].schema_name},
                    {"schema", channels[i].json_schema},
                    {"schemaEncoding", "jsonschema"}});
  return json{{"op", "advertise"}, {"channels", std::move(list)}}.dump();
}

std::string status_json(int level, std::string_view message) {
  return json{{"op", "status"}, {"level", level}, {"message", message}}.dump();
}

std::string message_data(std::uint32_t subscription_id, std::uint64_t log_time_ns, std::string_view payload) {
  std::string frame;
  frame.reserve(kMessageDataHeaderBytes + payload.size());
  frame.push_back(static_cast<char>(kMessageDataOpcode));
  for (int i = 0; i < 4; ++i) frame.push_back(static_cast<char>((subscription_id >> (8 * i)) & 0xFFU));
  for (int i = 0; i < 8; ++i) frame.push_back(static_cast<char>((log_time_ns >> (8 * i)) & 0xFFU));
  frame.append(payload);
  return frame;
}

namespace {

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && hex_digit(s[i + 1]) >= 0 && hex_digit(s[i + 2]) >= 0) {
      out.push_back(static_cast<char>(hex_digit(s[i + 1]) * 16 + hex_digit(s[i + 2])));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

// A u32 field of `j` (a JSON number that is a whole number in 0..2^32-1).
bool read_u32(const json& j, const char* key, std::uint32_t& out) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_unsigned()) return false;
  const auto v = it->get<std::uint64_t>();
  if (v > 0xFFFFFFFFULL) return false;
  out = static_cast<std::uint32_t>(v);
  return true;
}

}  // namespace

std::string query_parameter(std::string_view resource, std::string_view key) {
  const auto q = resource.find('?');
  if (q == std::string_view::npos) return {};
  std::string_view rest = resource.substr(q + 1);
  if (const auto hash = rest.find('#'); hash != std::string_view::npos) rest = rest.substr(0, hash);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    const auto eq = pair.find('=');
    if (pair.substr(0, eq) == key)
      return eq == std::string_view::npos ? std::string() : percent_decode(pair.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    rest.remove_prefix(amp + 1);
  }
  return {};
}

bool nested_deeper_than(std::string_view text, int max_depth) {
  int depth = 0;
  bool in_string = false;
  bool escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) return true;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return false;
}

jetswarm::Result<ClientOp> parse_client_op(std::string_view text) {
  using R = jetswarm::Result<ClientOp>;
  if (nested_deeper_than(text, kMaxClientJsonDepth))
    return R::failure("nested deeper than " + std::to_string(kMaxClientJsonDepth), kClosePolicyViolation);
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return R::failure("not a JSON object");
  const auto op = j.find("op");
  if (op == j.end() || !op->is_string()) return R::failure("no \"op\" string");
  ClientOp out;
  out.op = op->get<std::string>();
  if (out.op == "subscribe") {
    const auto subs = j.find("subscriptions");
    if (subs == j.end() || !subs->is_array()) return R::failure("subscribe: no \"subscriptions\" array");
    for (const auto& s : *subs) {
      Subscribe sub;
      if (!s.is_object() || !read_u32(s, "id", sub.id) || !read_u32(s, "channelId", sub.channel_id))
        return R::failure("subscribe: each subscription needs \"id\" and \"channelId\" (u32)");
      out.subscribe.push_back(sub);
    }
  } else if (out.op == "unsubscribe") {
    const auto ids = j.find("subscriptionIds");
    if (ids == j.end() || !ids->is_array()) return R::failure("unsubscribe: no \"subscriptionIds\" array");
    for (const auto& id : *ids) {
      if (!id.is_number_unsigned() || id.get<std::uint64_t>() > 0xFFFFFFFFULL)
        return R::failure("unsubscribe: each subscription id is a u32");
      out.unsubscribe.push_back(static_cast<std::uint32_t>(id.get<std::uint64_t>()));
    }
  }
  return out;
}

jetswarm::Result<> Subscriptions::add(const Subscribe& s, std::size_t n_channels) {
  using R = jetswarm::Result<>;
  if (by_id_.count(s.id) != 0U) return R::failure("subscription id " + std::to_string(s.id) + " is in use");
  if (s.channel_id == 0 || s.channel_id > n_channels)
    return R::failure("no channel " + std::to_string(s.channel_id) + " (advertised: 1.." + std::to_string(n_channels) +
                      ")");
  const std::size_t index = s.channel_id - 1;
  if (by_channel_.count(index) != 0U)
    return R::failure("channel " + std::to_string(s.channel_id) + " is already subscribed (subscription " +
                      std::to_string(by_channel_.at(index)) + ")");
  by_id_[s.id] = index;
  by_channel_[index] = s.id;
  return {};
}

jetswarm::Result<> Subscriptions::remove(std::uint32_t id) {
  const auto it = by_id_.find(id);
  if (it == by_id_.end()) return jetswarm::Result<>::failure("no subscription " + std::to_string(id));
  by_channel_.erase(it->second);
  by_id_.erase(it);
  return {};
}

const std::uint32_t* Subscriptions::on_channel(std::size_t index) const {
  const auto it = by_channel_.find(index);
  return it == by_channel_.end() ? nullptr : &it->second;
}

}  // namespace jetswarm::foxglove_live

// swarm-foxglove's parts that need no browser (operator/foxglove): the messageData framing, the
// protocol's JSON, the subscription rules, the per-channel rate limit and the slow-client rule, and the
// real server's handshake (subprotocol, token) on a loopback socket.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/foxglove/convert.hpp"
#include "jetswarm/foxglove_live/flow.hpp"
#include "jetswarm/foxglove_live/protocol.hpp"
#include "jetswarm/foxglove_live/server.hpp"

using namespace jetswarm;
using namespace jetswarm::foxglove_live;
using nlohmann::json;

TEST_CASE("messageData is opcode 0x01, the subscription id as u32 LE, the log time as u64 LE ns, then the payload") {
  const std::string frame = message_data(0x04030201U, 0x0C0B0A0908070605ULL, R"({"a":1})");
  REQUIRE(frame.size() == kMessageDataHeaderBytes + 7);
  const std::string expected_header = {'\x01', '\x01', '\x02', '\x03', '\x04', '\x05', '\x06',
                                       '\x07', '\x08', '\x09', '\x0A', '\x0B', '\x0C'};
  CHECK(frame.substr(0, kMessageDataHeaderBytes) == expected_header);
  CHECK(frame.substr(kMessageDataHeaderBytes) == R"({"a":1})");
}

TEST_CASE("serverInfo names the server, advertise gives every channel as json with its JSON Schema and ids from 1") {
  const json info = json::parse(server_info_json("swarm-foxglove", "42"));
  CHECK(info["op"] == "serverInfo");
  CHECK(info["name"] == "swarm-foxglove");
  CHECK(info["capabilities"].empty());
  CHECK(info["sessionId"] == "42");
  const auto channels = foxglove::channels();
  REQUIRE_FALSE(channels.empty());
  const json adv = json::parse(advertise_json(channels));
  CHECK(adv["op"] == "advertise");
  REQUIRE(adv["channels"].size() == channels.size());
  for (std::size_t i = 0; i < channels.size(); ++i) {
    const json& c = adv["channels"][i];
    CHECK(c["id"] == i + 1);
    CHECK(c["topic"] == std::string(channels[i].topic));
    CHECK(c["encoding"] == "json");
    CHECK(c["schemaName"] == std::string(channels[i].schema_name));
    CHECK(c["schema"] == std::string(channels[i].json_schema));
    CHECK(c["schemaEncoding"] == "jsonschema");
  }
  CHECK(json::parse(status_json(2, "no"))["level"] == 2);
}

TEST_CASE("a client's subscribe and unsubscribe are parsed, and a malformed one is refused with the reason") {
  const auto sub =
      parse_client_op(R"({"op":"subscribe","subscriptions":[{"id":0,"channelId":1},{"id":7,"channelId":2}]})");
  REQUIRE(sub);
  CHECK(sub->op == "subscribe");
  REQUIRE(sub->subscribe.size() == 2);
  CHECK(sub->subscribe[1].id == 7);
  CHECK(sub->subscribe[1].channel_id == 2);
  const auto unsub = parse_client_op(R"({"op":"unsubscribe","subscriptionIds":[0,7]})");
  REQUIRE(unsub);
  CHECK(unsub->unsubscribe == std::vector<std::uint32_t>{0, 7});
  CHECK(parse_client_op(R"({"op":"getParameters"})")->op == "getParameters");
  CHECK(parse_client_op("not json").error().message == "not a JSON object");
  CHECK(parse_client_op(R"({"subscriptions":[]})").error().message == "no \"op\" string");
  CHECK_FALSE(parse_client_op(R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":1}]})"));
  CHECK_FALSE(parse_client_op(R"({"op":"subscribe","subscriptions":[{"id":4294967296,"channelId":1}]})"));
  CHECK_FALSE(parse_client_op(R"({"op":"unsubscribe","subscriptionIds":["0"]})"));
}

TEST_CASE(
    "a client's message nested deeper than 16 is refused unparsed with the close code, brackets in strings not "
    "counted") {
  CHECK_FALSE(nested_deeper_than(R"({"op":"subscribe","subscriptions":[{"id":0,"channelId":1}]})", 3));
  CHECK(nested_deeper_than("[[[[", 3));
  CHECK_FALSE(nested_deeper_than(R"(["[[[[", "\"[[[["])", 1));  // an escaped quote does not end the string
  CHECK_FALSE(nested_deeper_than("[[]][[]]", 2));               // depth, not the count of brackets
  const std::string deep = std::string(60000, '[');
  const auto r = parse_client_op(deep);
  REQUIRE_FALSE(r);
  CHECK(r.error().message == "nested deeper than 16");
  CHECK(r.error().code == kClosePolicyViolation);
  CHECK(parse_client_op(R"({"op":"x","a":)" + std::string(15, '[') + std::string(15, ']') + "}"));
  CHECK(parse_client_op("not json").error().code == 0);  // malformed but harmless: a status, not a close
}

TEST_CASE("a client's message budget: the burst at once, then the rate, and the rest refused") {
  MessageBudget b(20.0, 100.0);
  int taken = 0;
  for (int i = 0; i < 150; ++i) taken += b.take(10.0) ? 1 : 0;
  CHECK(taken == 100);
  CHECK_FALSE(b.take(10.04));  // 0.8 of a message earned
  CHECK(b.take(10.05));        // one message after 1/20 s
  MessageBudget steady(20.0, 100.0);
  for (int i = 0; i < 400; ++i) REQUIRE(steady.take(i / 20.0));  // 20 a second for 20 s: never refused
}

TEST_CASE("the refusal log: one line a period, the next says how many were held back") {
  LogLimit log(1.0);
  std::uint64_t held = 99;
  CHECK(log.allow(5.0, held));
  CHECK(held == 0);
  CHECK_FALSE(log.allow(5.5, held));
  CHECK_FALSE(log.allow(5.9, held));
  CHECK(log.allow(6.0, held));
  CHECK(held == 2);
}

TEST_CASE("subscriptions: one per channel, an id used once, an unknown channel refused, unsubscribe frees both") {
  Subscriptions s;
  REQUIRE(s.add({5, 1}, 3));
  CHECK(*s.on_channel(0) == 5);
  CHECK(s.on_channel(1) == nullptr);
  CHECK(s.add({5, 2}, 3).error().message == "subscription id 5 is in use");
  CHECK(s.add({6, 1}, 3).error().message == "channel 1 is already subscribed (subscription 5)");
  CHECK(s.add({6, 4}, 3).error().message == "no channel 4 (advertised: 1..3)");
  CHECK_FALSE(s.add({6, 0}, 3));
  REQUIRE(s.remove(5));
  CHECK(s.on_channel(0) == nullptr);
  CHECK_FALSE(s.remove(5));
  CHECK(s.add({5, 1}, 3));
}

TEST_CASE("the rate limit: at most max_hz per channel, a message offered early waits and the newest wins") {
  Throttle t(2, 30.0);  // an interval of 1/30 s
  CHECK_FALSE(t.next_due_s());
  t.offer({0, 1, "a"});
  auto out = t.due(10.0);  // the first message of a channel goes at once
  REQUIRE(out.size() == 1);
  CHECK(out[0].json == "a");
  t.offer({0, 2, "b"});
  t.offer({1, 2, "x"});  // another channel: its own interval
  out = t.due(10.01);
  REQUIRE(out.size() == 1);
  CHECK(out[0].json == "x");
  t.offer({0, 3, "c"});  // replaces "b": the newest wins
  CHECK(t.replaced() == 1);
  REQUIRE(t.next_due_s());
  CHECK(*t.next_due_s() == doctest::Approx(10.0 + 1.0 / 30.0));
  CHECK(t.due(10.03).empty());
  out = t.due(10.0 + 1.0 / 30.0);
  REQUIRE(out.size() == 1);
  CHECK(out[0].json == "c");
  CHECK(out[0].log_time_ns == 3);
  CHECK_FALSE(t.next_due_s());
  // Offered at 120 Hz for one second, a channel sends 30.
  Throttle fast(1, 30.0);
  int sent = 0;
  for (int i = 0; i < 120; ++i) {
    fast.offer({0, 0, "m"});
    sent += static_cast<int>(fast.due(i / 120.0).size());
  }
  CHECK(sent == 30);
}

TEST_CASE(
    "the slow-client rule: above its unsent-bytes bound a client's messages are skipped, then it is served again") {
  SendGate g(1000);
  CHECK(g.admit(0));
  CHECK(g.admit(1000));
  CHECK_FALSE(g.admit(1001));
  CHECK_FALSE(g.admit(50000));
  CHECK(g.admit(10));  // drained
  CHECK(g.sent() == 3);
  CHECK(g.skipped() == 2);
}

TEST_CASE("the token of a connection's URL: its query parameter, percent-decoded") {
  CHECK(query_parameter("/?token=abc", "token") == "abc");
  CHECK(query_parameter("/live?x=1&token=a%2Bb%3D&y=2", "token") == "a+b=");
  CHECK(query_parameter("/?tokens=abc", "token").empty());
  CHECK(query_parameter("/", "token").empty());
  CHECK(query_parameter("/?token=abc#frag", "token") == "abc");
}

namespace {

// An HTTP upgrade request on a plain loopback socket; the response's head (up to the blank line).
std::string handshake(int port, const std::string& resource, const std::string& extra_headers) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return {};
  }
  const std::string req =
      "GET " + resource + " HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n" +
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" + extra_headers + "\r\n";
  if (::send(fd, req.data(), req.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(req.size())) {
    ::close(fd);
    return {};
  }
  std::string head;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (head.find("\r\n\r\n") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char buf[1024];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    head.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return head.substr(0, head.find("\r\n\r\n"));
}

}  // namespace

TEST_CASE(
    "the server's handshake: the foxglove subprotocol selected, none refused, the token needed when set, no body "
    "read") {
  zmq::context_t ctx{1};
  bus::Publisher bus_side(ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound());  // stands in for the backend
  ServerOptions o;
  o.backend = bus_side.endpoint();
  o.port = 0;
  o.access.token = "watch-token-123";
  o.access.protect_watch = true;
  Server server(o);
  REQUIRE(server.start());
  REQUIRE(server.port() > 0);
  const std::string proto = "Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n";

  const auto ok = handshake(server.port(), "/?token=watch-token-123", proto);
  CHECK(ok.starts_with("HTTP/1.1 101"));
  CHECK(ok.find("Sec-WebSocket-Protocol: foxglove.websocket.v1") != std::string::npos);
  CHECK(handshake(server.port(), "/", proto + "Authorization: Bearer watch-token-123\r\n").starts_with("HTTP/1.1 101"));
  CHECK(handshake(server.port(), "/", proto).starts_with("HTTP/1.1 401"));
  CHECK(handshake(server.port(), "/?token=wrong-token-000", proto).starts_with("HTTP/1.1 401"));
  CHECK(handshake(server.port(), "/?token=watch-token-123", "Sec-WebSocket-Protocol: other.v1\r\n")
            .starts_with("HTTP/1.1 400"));
  // A body on the handshake is refused before it is read (websocketpp would store up to 32 MB of it).
  CHECK(handshake(server.port(), "/?token=watch-token-123", proto + "Content-Length: 20000000\r\n")
            .starts_with("HTTP/1.1 413"));
  server.stop();
  server.wait();
}

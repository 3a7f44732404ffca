#include "jetswarm/foxglove_live/server.hpp"

#include <spdlog/spdlog.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <thread>

#include "jetswarm/foxglove/convert.hpp"
#include "jetswarm/foxglove_live/flow.hpp"
#include "jetswarm/foxglove_live/protocol.hpp"
#include "jetswarm/foxglove_live/transport.hpp"
#include "jetswarm/time.hpp"

namespace jetswarm::foxglove_live {

namespace {

std::uint64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000000ULL + static_cast<std::uint64_t>(ts.tv_nsec);
}

// The most hand-offs from the bus thread to the WebSocket thread not yet run; beyond it the bus
// thread drops (the WebSocket thread never blocks, so this is a guard, not a rule that fires).
constexpr int kMaxPostsInFlight = 256;

}  // namespace

struct Server::Impl {
  explicit Impl(ServerOptions o) : options(std::move(o)), gate_template(options.max_buffered_bytes) {}

  struct Client {
    std::string remote;
    Subscriptions subscriptions;
    SendGate gate;
    MessageBudget budget;
  };

  ServerOptions options;
  SendGate gate_template;
  zmq::context_t context{1};
  std::unique_ptr<bus::Subscriber> subscriber;
  Transport transport;
  std::map<ClientId, Client> clients;  // the WebSocket thread's only
  std::thread bus_thread;
  std::thread ws_thread;
  std::atomic<bool> stopping{false};
  std::atomic<bool> ws_done{false};
  std::atomic<int> posts_in_flight{0};
  std::atomic<std::uint64_t> bus_messages{0}, published{0}, sent{0}, skipped{0}, refused{0};
  LogLimit refused_log;  // the WebSocket thread's only
  std::atomic<int> n_clients{0};
  std::string session_id;

  Verdict validate(const Handshake& h) const {
    Verdict v;
    if (std::find(h.subprotocols.begin(), h.subprotocols.end(), kSubprotocol) == h.subprotocols.end()) {
      v.status = 400;
      v.reason = "this server speaks the subprotocol " + std::string(kSubprotocol);
      spdlog::info("{}: refused: no {} subprotocol", h.remote, kSubprotocol);
      return v;
    }
    const std::string presented =
        dashboard::presented_token(h.authorization, query_parameter(h.resource, "token"), dashboard::Endpoint::watch);
    if (!dashboard::allowed(options.access, dashboard::Endpoint::watch, presented)) {
      v.status = 401;
      v.reason = "a token is needed: ws://HOST:PORT/?token=...";
      spdlog::info("{}: refused: {} token", h.remote, presented.empty() ? "no" : "wrong");
      return v;
    }
    if (n_clients.load() >= options.max_clients) {
      v.status = 503;
      v.reason = "too many clients (--max-clients " + std::to_string(options.max_clients) + ")";
      return v;
    }
    v.accept = true;
    v.subprotocol = std::string(kSubprotocol);
    return v;
  }

  void on_open(ClientId id, const std::string& remote) {
    clients.emplace(
        id,
        Client{remote, {}, gate_template, MessageBudget(options.client_messages_per_s, options.client_message_burst)});
    n_clients.store(static_cast<int>(clients.size()));
    transport.send_text(id, server_info_json("swarm-foxglove", session_id));
    transport.send_text(id, advertise_json(foxglove::channels()));
    spdlog::info("client {} ({}) connected", id, remote);
  }

  // A status for the client, unless it has not taken what it was sent: replies to a client that does not
  // read would grow without bound, so they obey the slow-client rule too.
  void reply(ClientId id, int level, const std::string& message) {
    if (transport.buffered(id) <= options.max_buffered_bytes) transport.send_text(id, status_json(level, message));
  }

  // Counts and logs a client closed for what it sent (at most a line a second: many may misbehave at once).
  void refuse(ClientId id, const std::string& remote, const std::string& why) {
    ++refused;
    std::uint64_t held_back = 0;
    if (refused_log.allow(monotonic_s(), held_back))
      spdlog::warn("client {} ({}) closed: {} ({} more closed for what they sent since the last such line)", id, remote,
                   why, held_back);
  }

  // Every frame a client sends is charged to its budget; one past it closes the client. False then.
  bool charge(ClientId id) {
    const auto it = clients.find(id);
    if (it == clients.end()) return false;
    if (it->second.budget.take(monotonic_s())) return true;
    const std::string why = "more than " + std::to_string(static_cast<int>(options.client_message_burst)) +
                            " messages at once or " + std::to_string(static_cast<int>(options.client_messages_per_s)) +
                            " a second";
    transport.close(id, kClosePolicyViolation, why);
    refuse(id, it->second.remote, why);
    return false;
  }

  bool on_ping(ClientId id) { return charge(id) && transport.buffered(id) <= options.max_buffered_bytes; }

  void on_binary(ClientId id) {
    if (charge(id)) reply(id, 1, "binary messages are not supported: this server only streams");
  }

  void on_text(ClientId id, const std::string& text) {
    if (!charge(id)) return;
    Client& c = clients.at(id);
    const auto op = parse_client_op(text);
    if (!op && op.error().code == kClosePolicyViolation) {
      transport.close(id, kClosePolicyViolation, op.error().message);
      refuse(id, c.remote, "a message " + op.error().message);
    } else if (!op) {
      reply(id, 2, "refused a message: " + op.error().message);
    } else {
      apply(id, c, *op);
    }
  }

  void apply(ClientId id, Client& c, const ClientOp& op) {
    if (op.op == "subscribe") {
      for (const auto& s : op.subscribe)
        if (auto r = c.subscriptions.add(s, foxglove::channels().size()); !r)
          reply(id, 1, "subscribe: " + r.error().message);
    } else if (op.op == "unsubscribe") {
      for (const auto sid : op.unsubscribe)
        if (auto r = c.subscriptions.remove(sid); !r) reply(id, 1, "unsubscribe: " + r.error().message);
    } else {
      reply(id, 1, "'" + op.op + "' is not supported: this server only streams");
    }
  }

  void on_close(ClientId id, const std::string& refused_by_transport) {
    const auto it = clients.find(id);
    if (it == clients.end()) return;
    if (!refused_by_transport.empty()) refuse(id, it->second.remote, refused_by_transport);
    spdlog::info("client {} ({}) closed: {} messages sent, {} skipped while it was slow", id, it->second.remote,
                 it->second.gate.sent(), it->second.gate.skipped());
    clients.erase(it);
    n_clients.store(static_cast<int>(clients.size()));
  }

  // On the WebSocket thread: one message to every client subscribed to its channel.
  void deliver(const Outgoing& m) {
    for (auto& [id, c] : clients) {
      const std::uint32_t* sub = c.subscriptions.on_channel(m.channel);
      if (sub == nullptr) continue;
      if (!c.gate.admit(transport.buffered(id))) {
        ++skipped;
        continue;
      }
      if (transport.send_binary(id, message_data(*sub, m.log_time_ns, m.json))) ++sent;
    }
  }

  // On the bus thread: never waits on the WebSocket thread.
  void publish(Outgoing m) {
    if (posts_in_flight.load() >= kMaxPostsInFlight) return;
    ++posts_in_flight;
    ++published;
    auto shared = std::make_shared<Outgoing>(std::move(m));
    transport.post([this, shared] {
      --posts_in_flight;
      deliver(*shared);
    });
  }

  void bus_loop() {
    // Every scene whole (deletes all, resends all, trails too): the rate limit and a slow client drop
    // updates, so none may depend on the one before it. Each poses frame drawn (frame_period_s 0): a
    // converter's own period would alias with the camera's (every other frame of 38 Hz is 19 Hz);
    // the rate limit keeps the newest instead.
    foxglove::ConverterOptions converter_options = options.converter;
    converter_options.full_updates = true;
    foxglove::Converter converter(converter_options);
    Throttle throttle(foxglove::channels().size(), options.max_hz);
    std::vector<foxglove::Message> converted;
    while (!stopping.load()) {
      const auto next = throttle.next_due_s();
      const double wait_s = next ? std::clamp(*next - monotonic_s(), 0.0, 0.05) : 0.05;
      if (auto raw = subscriber->receive_raw(std::chrono::milliseconds(static_cast<int>(std::ceil(wait_s * 1000.0))))) {
        ++bus_messages;
        const std::uint64_t log_time = realtime_ns();
        converted.clear();
        converter.on_bus(std::string_view(raw->topic.data<char>(), raw->topic.size()),
                         std::span<const std::byte>(raw->payload.data<std::byte>(), raw->payload.size()), log_time,
                         converted);
        for (auto& c : converted) throttle.offer(Outgoing{c.channel, log_time, std::move(c.json)});
      }
      for (auto& m : throttle.due(monotonic_s())) publish(std::move(m));
    }
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

Server::~Server() {
  stop();
  wait();
}

jetswarm::Result<> Server::start() {
  Impl& m = *impl_;
  m.session_id = std::to_string(realtime_ns());
  bus::SocketOptions so;
  so.curve = m.options.curve;
  try {
    m.subscriber = std::make_unique<bus::Subscriber>(m.context, m.options.backend, so);
  } catch (const zmq::error_t& e) {
    return jetswarm::Result<>::failure("cannot connect to the bus at '" + m.options.backend + "': " + e.what());
  }
  m.subscriber->subscribe("");
  TransportHandlers h;
  h.validate = [&m](const Handshake& hs) { return m.validate(hs); };
  h.on_open = [&m](ClientId id, const std::string& remote) { m.on_open(id, remote); };
  h.on_text = [&m](ClientId id, const std::string& text) { m.on_text(id, text); };
  h.on_binary = [&m](ClientId id) { m.on_binary(id); };
  h.on_ping = [&m](ClientId id) { return m.on_ping(id); };
  h.on_pong = [&m](ClientId id) { m.charge(id); };
  h.on_close = [&m](ClientId id, const std::string& refused) { m.on_close(id, refused); };
  TransportLimits limits;
  limits.send_buffer_bytes = m.options.socket_send_buffer_bytes;
  limits.max_message_bytes = kMaxClientMessageBytes;
  if (auto error = m.transport.listen(m.options.host, m.options.port, std::move(h), limits))
    return jetswarm::Result<>::failure(*error);
  m.ws_thread = std::thread([&m] {
    m.transport.run();
    m.ws_done.store(true);
  });
  m.bus_thread = std::thread([&m] { m.bus_loop(); });
  return {};
}

int Server::port() const { return impl_->transport.port(); }

void Server::stop() {
  Impl& m = *impl_;
  if (m.stopping.exchange(true)) return;
  if (m.ws_thread.joinable()) m.transport.post([&m] { m.transport.shut_down(); });
}

void Server::wait() {
  Impl& m = *impl_;
  if (m.bus_thread.joinable()) m.bus_thread.join();
  if (m.ws_thread.joinable()) {
    // The clients' close handshakes, then the loop ends by itself; bounded by the transport's 1 s
    // close timeout, after which it is stopped.
    for (int i = 0; i < 150 && !m.ws_done.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    m.transport.stop();
    m.ws_thread.join();
  }
  m.subscriber.reset();
}

ServerStats Server::stats() const {
  const Impl& m = *impl_;
  return {m.bus_messages.load(), m.published.load(), m.sent.load(),
          m.skipped.load(),      m.refused.load(),   m.n_clients.load()};
}

}  // namespace jetswarm::foxglove_live

#include "jetswarm/bus/client.hpp"

#include <algorithm>
#include <type_traits>
#include <variant>

namespace jetswarm::bus {

void apply_options(zmq::socket_t& socket, const SocketOptions& options) {
  socket.set(zmq::sockopt::sndhwm, options.send_hwm);
  socket.set(zmq::sockopt::rcvhwm, options.receive_hwm);
  socket.set(zmq::sockopt::linger, 0);  // a stopping process must not hang on undelivered messages
  socket.set(zmq::sockopt::reconnect_ivl, options.reconnect_ivl_ms);
  socket.set(zmq::sockopt::reconnect_ivl_max, options.reconnect_ivl_max_ms);
  if (options.curve) {
    socket.set(zmq::sockopt::curve_serverkey, options.curve->server_public_z85);
    socket.set(zmq::sockopt::curve_publickey, options.curve->public_z85);
    socket.set(zmq::sockopt::curve_secretkey, options.curve->secret_z85);
  }
}

namespace {
/// Binds or connects to every endpoint of the list; returns how many, and the endpoints (bound ones
/// resolved) comma-separated in `out`.
std::size_t attach(zmq::socket_t& socket, const std::string& list, bool bind, std::string& out) {
  auto endpoints = split_endpoints(list);
  if (endpoints.empty()) endpoints.push_back(list);  // ZeroMQ refuses it with its own error, as before
  out.clear();
  for (const auto& endpoint : endpoints) {
    if (!out.empty()) out += ',';
    if (bind) {
      socket.bind(endpoint);
      out += socket.get(zmq::sockopt::last_endpoint);
    } else {
      socket.connect(endpoint);
      out += endpoint;
    }
  }
  return endpoints.size();
}
}  // namespace

Publisher::Publisher(zmq::context_t& context, const std::string& endpoint, const SocketOptions& options)
    : socket_(context, zmq::socket_type::pub) {
  apply_options(socket_, options);
  // Several brokers: queue only to connections that are up. Otherwise the pipe to a dead broker keeps
  // filling while it is down and the restarted broker gets seconds-old poses and states, older than the
  // subscribers' duplicate window remembers (measured: bench-e2e --kill-broker-at, state p99 5.3 s).
  if (!options.bind && split_endpoints(endpoint).size() > 1) socket_.set(zmq::sockopt::immediate, 1);
  (void)attach(socket_, endpoint, options.bind, endpoint_);
}

bool Publisher::publish_raw(std::string_view topic, Bytes payload) {
  const auto first =
      socket_.send(zmq::buffer(topic.data(), topic.size()), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
  if (!first) return false;
  // Once the first frame is accepted the second always is: ZeroMQ queues multipart messages atomically.
  return socket_.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait).has_value();
}

bool Publisher::publish(const Message& message) {
  const Buffer payload = encode(message);
  return publish_raw(topic_of(message), payload);
}

std::string Publisher::endpoint() const { return endpoint_; }

Subscriber::Subscriber(zmq::context_t& context, const std::string& endpoint, const SocketOptions& options)
    : context_(context), socket_(context, zmq::socket_type::sub) {
  apply_options(socket_, options);
  if (attach(socket_, endpoint, options.bind, endpoint_) > 1) duplicates_.emplace();
}

void Subscriber::watch_connections() {
  if (!watch_) watch_ = std::make_unique<ConnectionWatch>(context_, socket_);
}

bool Subscriber::connection_made() {
  if (watch_ && watch_->made()) connection_pending_ = true;
  return connection_pending_;
}

void Subscriber::subscribe(std::string_view prefix) { socket_.set(zmq::sockopt::subscribe, prefix); }
void Subscriber::unsubscribe(std::string_view prefix) { socket_.set(zmq::sockopt::unsubscribe, prefix); }

std::string Subscriber::endpoint() const { return endpoint_; }

std::optional<Subscriber::Raw> Subscriber::read_one(bool wait, std::chrono::milliseconds timeout) {
  Raw raw;
  // Before each read, so that a message read next did not come over a connection not yet seen; one made
  // during a batch (no wait) ends it there.
  if (connection_made() && !wait) return std::nullopt;
  // Try first, poll only when nothing is queued: under load that saves a poll per message.
  if (!socket_.recv(raw.topic, zmq::recv_flags::dontwait)) {
    if (!wait) return std::nullopt;
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, timeout) == 0) return std::nullopt;
    (void)connection_made();
    if (!socket_.recv(raw.topic, zmq::recv_flags::dontwait)) return std::nullopt;
  }
  bool bad = false;
  if (!raw.topic.more()) {
    bad = true;
  } else {
    (void)socket_.recv(raw.payload);  // the rest of a multipart message is already here
    while (raw.payload.more()) {      // more than two frames: drain and reject
      bad = true;
      zmq::message_t extra;
      (void)socket_.recv(extra);
      if (!extra.more()) break;
    }
  }
  if (bad) {
    rejections_.record(raw.topic.to_string_view(), {RejectReason::bad_framing, "", "expected [topic, payload]"});
    return Raw{};  // empty topic marks "consumed, nothing usable"
  }
  if (duplicates_) {
    // Unreadable keys pass: the decoder refuses and counts those.
    const auto key = message_key(raw.topic.to_string_view(),
                                 {static_cast<const std::uint8_t*>(raw.payload.data()), raw.payload.size()});
    if (key && duplicates_->duplicate(*key)) return Raw{};
  }
  return raw;
}

std::optional<Subscriber::Raw> Subscriber::receive_raw(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    auto raw = read_one(true, std::max(left, std::chrono::milliseconds(0)));
    if (!raw) return std::nullopt;
    if (raw->topic.size() > 0 || raw->payload.size() > 0) return raw;
    if (left.count() <= 0) return std::nullopt;
  }
}

std::optional<Received> Subscriber::receive(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    auto raw = receive_raw(std::max(left, std::chrono::milliseconds(0)));
    if (!raw) return std::nullopt;
    const auto topic = raw->topic.to_string_view();
    auto decoded = decode_message(topic, {static_cast<const std::uint8_t*>(raw->payload.data()), raw->payload.size()});
    if (decoded) return Received{std::string(topic), std::move(decoded).value()};
    rejections_.record(topic, decoded.error());
    if (left.count() <= 0) return std::nullopt;
  }
}

namespace {

// The group a group command names; "" for every other message.
std::string_view group_of(const Message& m) {
  const std::string* g = command_group(m);
  return g ? std::string_view(*g) : std::string_view();
}

std::string latest_key(std::string_view topic, std::string_view group) {
  std::string key(topic);
  key += '\0';
  key += group;
  return key;
}

}  // namespace

void Latest::put(std::string_view topic, Message message) {
  const std::string_view group = group_of(message);
  std::string key = latest_key(topic, group);
  if (const auto it = index_.find(key); it != index_.end()) {
    dead_[it->second] = 1;
    dirty_ = true;
    it->second = entries_.size();
  } else {
    index_.emplace(std::move(key), entries_.size());
  }
  std::string g(group);
  entries_.push_back({std::string(topic), std::move(g), std::move(message)});
  dead_.push_back(0);
}

void Latest::compact() const {
  if (!dirty_) return;
  std::size_t out = 0;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    if (dead_[i]) continue;
    if (out != i) entries_[out] = std::move(entries_[i]);
    index_[latest_key(entries_[out].topic, entries_[out].group)] = out;
    ++out;
  }
  entries_.resize(out);
  dead_.assign(out, 0);
  dirty_ = false;
}

const Message* Latest::find(std::string_view topic) const {
  compact();
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it)
    if (it->topic == topic) return &it->message;
  return nullptr;
}

Latest Subscriber::poll_latest(std::chrono::milliseconds timeout, std::size_t max_drain) {
  std::vector<zmq::message_t> none;
  return poll_latest(timeout, {}, none, max_drain);
}

Latest Subscriber::poll_latest(std::chrono::milliseconds timeout, std::string_view raw_topic,
                               std::vector<zmq::message_t>& raw, std::size_t max_drain) {
  const RawFeed feed{raw_topic, &raw};
  return poll_latest(timeout, raw_topic.empty() ? std::span<const RawFeed>() : std::span(&feed, 1), max_drain);
}

Latest Subscriber::poll_latest(std::chrono::milliseconds timeout, std::span<const RawFeed> raw, std::size_t max_drain) {
  Latest latest;
  bool wait = true;
  for (std::size_t i = 0; i < max_drain; ++i) {
    auto one = read_one(wait, timeout);
    if (wait) {  // the batch's first read: a connection made before it is this batch's; one made later, the next's
      latest.after_connection = connection_pending_;
      connection_pending_ = false;
    }
    if (!one) break;
    wait = false;  // after the first message only take what is already queued
    if (one->topic.size() == 0 && one->payload.size() == 0) continue;
    const auto topic = one->topic.to_string_view();
    const auto feed = std::find_if(raw.begin(), raw.end(), [&](const RawFeed& f) { return f.topic == topic; });
    if (feed != raw.end()) {
      feed->into->push_back(std::move(one->payload));
      continue;
    }
    auto decoded = decode_message(topic, {static_cast<const std::uint8_t*>(one->payload.data()), one->payload.size()});
    if (!decoded) {
      rejections_.record(topic, decoded.error());
      continue;
    }
    // A later valid message replaces an earlier one of its topic (and group); a later invalid one leaves
    // the earlier valid.
    latest.put(topic, std::move(decoded).value());
  }
  return latest;
}

}  // namespace jetswarm::bus

// Publisher and Subscriber: RAII over cppzmq sockets, typed publish, prefix subscriptions, and a
// poll that hands back only the newest message per topic. ZeroMQ reconnects by itself; high-water
// marks bound every queue, so a slow reader drops old messages instead of growing memory.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>
#include <zmq.hpp>

#include "jetswarm/bus/connection_watch.hpp"
#include "jetswarm/bus/duplicates.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/bus/rejections.hpp"

namespace jetswarm::bus {

/// Default broker endpoints (swarm-broker's defaults, seen from a client on the same host).
inline constexpr std::string_view kDefaultFrontend = "tcp://127.0.0.1:5555";
inline constexpr std::string_view kDefaultBackend = "tcp://127.0.0.1:5556";

/// A client's CURVE keys (Z85) and the server's public key it trusts.
struct CurveClientKeys {
  std::string public_z85;
  std::string secret_z85;
  std::string server_public_z85;
};

struct SocketOptions {
  int send_hwm = 1000;     // messages queued per peer before PUB drops
  int receive_hwm = 1000;  // messages queued before SUB drops (the newest survive in poll_latest)
  int reconnect_ivl_ms = 100;
  int reconnect_ivl_max_ms = 2000;
  std::optional<CurveClientKeys> curve;
  /// Bind instead of connect: for a direct link without a broker (tests, the benchmark).
  bool bind = false;

  /// Defaults, but binding (designated initialisers would trip -Wmissing-field-initializers).
  static SocketOptions bound() {
    SocketOptions o;
    o.bind = true;
    return o;
  }
};

/// Publishes on one socket (connects to the broker's frontend by default). `endpoint` may be a
/// comma-separated list (split_endpoints): the socket connects to each, and ZeroMQ delivers every message
/// to each broker (a standby broker, docs/DEPLOY.md). Not thread-safe: one Publisher per thread.
class Publisher {
 public:
  Publisher(zmq::context_t& context, const std::string& endpoint, const SocketOptions& options = {});

  /// Sends [topic, payload]. Never blocks: at the high-water mark ZeroMQ drops the message and
  /// this returns false.
  bool publish_raw(std::string_view topic, Bytes payload);
  /// Encodes `message` and publishes it on its topic (topic_of).
  bool publish(const Message& message);

  /// The endpoint actually bound (with the port filled in when binding to port 0 or '*'); several,
  /// comma-separated, as given.
  std::string endpoint() const;
  zmq::socket_t& socket() { return socket_; }

 private:
  zmq::socket_t socket_;
  std::string endpoint_;
};

/// One received message that passed decoding.
struct Received {
  std::string topic;
  Message message;
};

/// The newest valid message of each topic, and of each (topic, group) for the group commands (formation,
/// goal, path, params: every group shares the topic, docs/PROTOCOL.md 4a), in the order of their newest
/// arrival. Two groups' formations that arrive in one drain (the broker's replay) both stay, the older
/// first, so the newest membership wins when they are applied in order.
class Latest {
 public:
  struct Entry {
    std::string topic;
    std::string group;  // "" but for the group commands
    Message message;
  };
  /// `message` as the newest of its (topic, group): an older one of the same key leaves the order.
  void put(std::string_view topic, Message message);
  /// In arrival order (each key at its newest).
  std::vector<Entry>::const_iterator begin() const {
    compact();
    return entries_.begin();
  }
  std::vector<Entry>::const_iterator end() const {
    compact();
    return entries_.end();
  }
  std::size_t size() const {
    compact();
    return entries_.size();
  }
  bool empty() const { return size() == 0; }
  /// The newest message under `topic`, of any group; nullptr when none.
  const Message* find(std::string_view topic) const;

  /// With Subscriber::watch_connections(): this batch came after a connection was made (a broker came
  /// back); everything in it may have come over the new connection. A batch never spans a connection.
  bool after_connection = false;

 private:
  void compact() const;
  mutable std::vector<Entry> entries_;
  mutable std::vector<char> dead_;                                 // per entry: replaced by a newer one of its key
  mutable std::map<std::string, std::size_t, std::less<>> index_;  // topic '\\0' group -> its entry's position
  mutable bool dirty_ = false;
};

/// The newest `T` under `topic` in a poll_latest() result, or nullptr.
template <class T>
const T* find(const Latest& latest, std::string_view topic) {
  const Message* m = latest.find(topic);
  return m == nullptr ? nullptr : std::get_if<T>(m);
}

/// Subscribes by topic prefix on one socket (connects to the broker's backend by default). Every
/// message is decoded; rejected ones are counted and logged (rejections()) and never returned.
/// `endpoint` may be a comma-separated list (several brokers): the socket connects to each, and every copy
/// of a message after the first is dropped by (source, seq) (DuplicateFilter) before it is decoded or
/// returned, raw or not. With one endpoint nothing is filtered, as before.
class Subscriber {
 public:
  Subscriber(zmq::context_t& context, const std::string& endpoint, const SocketOptions& options = {});

  /// Subscribes to every topic starting with `prefix` (use the helpers in topics.hpp, which end
  /// ids with '/').
  void subscribe(std::string_view prefix);
  void unsubscribe(std::string_view prefix);

  struct Raw {
    zmq::message_t topic;
    zmq::message_t payload;
  };
  /// The next [topic, payload] as received, undecoded; nullopt after `timeout` (or a bad frame
  /// count, which is counted as bad_framing).
  std::optional<Raw> receive_raw(std::chrono::milliseconds timeout);
  /// The next message that decodes, waiting at most `timeout` in total.
  std::optional<Received> receive(std::chrono::milliseconds timeout);
  /// Waits up to `timeout` for a message, then drains everything queued (at most `max_drain`) and
  /// returns the newest valid message of each topic. Empty after a timeout.
  Latest poll_latest(std::chrono::milliseconds timeout, std::size_t max_drain = 100000);
  /// The same, but payloads on the topic `raw_topic` (a whole topic, e.g. kPosesTopic) are not decoded:
  /// they are appended to `raw`, oldest first, for the caller to read in place (PosesView: a robot reads
  /// the entries it needs) and to count with record_rejection() when it refuses one.
  Latest poll_latest(std::chrono::milliseconds timeout, std::string_view raw_topic, std::vector<zmq::message_t>& raw,
                     std::size_t max_drain = 100000);
  /// The same for several raw topics, each into its own list (a robot: `poses` and `cmd/velocity`).
  struct RawFeed {
    std::string_view topic;
    std::vector<zmq::message_t>* into;
  };
  Latest poll_latest(std::chrono::milliseconds timeout, std::span<const RawFeed> raw, std::size_t max_drain = 100000);
  /// Counts and logs a message the caller refused (as this subscriber's own refusals are).
  void record_rejection(std::string_view topic, const DecodeError& error) { rejections_.record(topic, error); }

  const RejectionLog& rejections() const { return rejections_; }
  /// Copies dropped as duplicates (0 with one endpoint).
  std::uint64_t duplicates_dropped() const { return duplicates_ ? duplicates_->dropped() : 0; }
  std::string endpoint() const;
  zmq::socket_t& socket() { return socket_; }

  /// From now on poll_latest() tells which batches follow a new connection (Latest::after_connection)
  /// and ends a batch where one was made. A robot waits for its brokers' e-stop word after each.
  void watch_connections();

 private:
  std::optional<Raw> read_one(bool wait, std::chrono::milliseconds timeout);
  bool connection_made();
  zmq::context_t& context_;
  zmq::socket_t socket_;
  std::string endpoint_;
  RejectionLog rejections_{"bus subscriber"};
  std::optional<DuplicateFilter> duplicates_;  // with more than one endpoint
  std::unique_ptr<ConnectionWatch> watch_;     // after socket_: stopped before it closes
  bool connection_pending_ = false;            // made, not yet reported by a batch
};

/// Applies HWMs, reconnect intervals and CURVE client keys to a socket (for code that makes its
/// own sockets, e.g. the broker's benchmark).
void apply_options(zmq::socket_t& socket, const SocketOptions& options);

}  // namespace jetswarm::bus

#include "jetswarm/broker/broker.hpp"

#include <spdlog/spdlog.h>
#include <zmq.h>

#include <array>
#include <filesystem>
#include <set>
#include <unordered_map>
#include <zmq.hpp>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/bus/rejections.hpp"
#include "jetswarm/bus/topics.hpp"

namespace jetswarm::broker {

using bus::Result;
using Clock = std::chrono::steady_clock;

namespace {

double seconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

/// The topics the broker latches: a fixed set (docs/PROTOCOL.md, section 4), so no client can grow
/// it or crowd the real commands out with invented ones.
constexpr std::array<std::string_view, 6> kLatchedTopics = {
    bus::kObstaclesTopic, bus::kFormationTopic, bus::kGoalTopic, bus::kPathTopic, bus::kParamsTopic, bus::kEstopTopic};

/// Index in kLatchedTopics, or -1.
int latched_slot(std::string_view topic) {
  for (std::size_t i = 0; i < kLatchedTopics.size(); ++i)
    if (topic == kLatchedTopics[i]) return static_cast<int>(i);
  return -1;
}

struct TopicCounter {
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;
  std::uint64_t messages_at_last_stats = 0;
  std::uint64_t bytes_at_last_stats = 0;
};

/// Counts connected peers of one socket from its monitor events (accepted until disconnected,
/// keyed by file descriptor).
struct PeerCounter {
  const char* role;  // "publisher", "subscriber"
  zmq::socket_t monitor;
  std::set<std::uint32_t> peers;
};

}  // namespace

struct Broker::Impl {
  BrokerConfig config;
  zmq::context_t context{1};
  zmq::socket_t zap{context, zmq::socket_type::rep};
  zmq::socket_t frontend{context, zmq::socket_type::xsub};
  zmq::socket_t backend{context, zmq::socket_type::xpub};
  PeerCounter publishers{"publisher", zmq::socket_t(context, zmq::socket_type::pair), {}};
  PeerCounter subscribers{"subscriber", zmq::socket_t(context, zmq::socket_type::pair), {}};
  std::string frontend_endpoint;
  std::string backend_endpoint;
  std::string public_key;
  std::set<std::string> allowed_clients;  // raw 32-byte keys

  LatchedMap latched;
  bool dirty = false;
  // What the state file holds for cmd/estop since the last successful write: an engaged e-stop is
  // written (fsync'd) before it is forwarded whenever the file may still say released (issue 13).
  bool persisted_estop_engaged = false;
  Clock::time_point last_persist{};
  std::unordered_map<std::string, TopicCounter> counters;
  Clock::time_point started = Clock::now();
  Clock::time_point last_stats = started;
  // Latched topics whose payload did not decode (garbage, truncated, NaN, out of range) and cmd/
  // topics outside the fixed set: forwarded, never latched, counted and logged at most once a second.
  bus::RejectionLog rejected{"swarm-broker latched cache"};

  bool on_frontend();  // false when nothing was waiting
  bool on_backend();
  void on_zap();
  void on_monitor(PeerCounter& peers);
  void publish_stats(Clock::time_point now);
  void persist(Clock::time_point now, bool force);
  void send_latched(const std::string& topic, const bus::Buffer& payload);
  void latch(std::string_view topic, const std::vector<zmq::message_t>& frames);
};

namespace {

/// The cached e-stop's word; a missing or undecodable one counts as released (not proven engaged).
bool estop_engaged(const LatchedMap& latched) {
  const auto it = latched.find(bus::kEstopTopic);
  if (it == latched.end()) return false;
  const auto e = bus::decode<bus::EstopCmd>(it->second);
  return e && e.value().engaged;
}

std::vector<zmq::message_t> recv_multipart(zmq::socket_t& s) {
  std::vector<zmq::message_t> frames;
  for (;;) {
    zmq::message_t m;
    if (!s.recv(m, zmq::recv_flags::dontwait)) break;
    const bool more = m.more();
    frames.push_back(std::move(m));
    if (!more) break;
  }
  return frames;
}

}  // namespace

void Broker::Impl::send_latched(const std::string& topic, const bus::Buffer& payload) {
  backend.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
  backend.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
}

void Broker::Impl::latch(std::string_view topic, const std::vector<zmq::message_t>& frames) {
  if (latched_slot(topic) < 0) {
    rejected.record(topic,
                    {bus::RejectReason::unknown_topic, "", "not a latched command topic: forwarded, not cached"});
    return;
  }
  if (frames.size() != 2) {
    rejected.record(topic, {bus::RejectReason::bad_framing, "", "not [topic, payload]: forwarded, not cached"});
    return;
  }
  const bus::Bytes payload{static_cast<const std::uint8_t*>(frames[1].data()), frames[1].size()};
  // Only what the bus library's decoder accepts replaces the last good value.
  const auto decoded = bus::decode_message(topic, payload);
  if (!decoded) {
    rejected.record(topic, decoded.error());
    return;
  }
  // Cached before forwarding, so a replay triggered by a subscription processed later never sends an
  // older value after this one.
  latched[std::string(topic)].assign(payload.begin(), payload.end());
  dirty = true;
  if (const auto* e = std::get_if<bus::EstopCmd>(&decoded.value()); e && e->engaged && !persisted_estop_engaged)
    persist(Clock::now(), true);
}

bool Broker::Impl::on_frontend() {
  auto frames = recv_multipart(frontend);
  if (frames.empty()) return false;
  const std::string_view topic = frames[0].to_string_view();
  std::size_t bytes = 0;
  for (const auto& f : frames) bytes += f.size();

  auto it = counters.find(std::string(topic));
  if (it == counters.end()) {
    // A bounded table: a client inventing topics must not grow the broker's memory.
    const std::string key = counters.size() < config.max_counted_topics ? std::string(topic) : "(other)";
    it = counters.try_emplace(key).first;
  }
  ++it->second.messages;
  it->second.bytes += bytes;

  if (bus::is_latched(topic)) latch(topic, frames);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto flags =
        i + 1 < frames.size() ? zmq::send_flags::sndmore | zmq::send_flags::dontwait : zmq::send_flags::dontwait;
    backend.send(frames[i], flags);
  }
  return true;
}

bool Broker::Impl::on_backend() {
  auto frames = recv_multipart(backend);
  if (frames.empty()) return false;
  // Subscription messages: 0x01 + prefix (subscribe) or 0x00 + prefix (unsubscribe). XPUB_VERBOSE
  // passes every subscribe, also repeats, so a re-subscribing robot gets the replay too.
  // They are not forwarded: the frontend subscribes to everything (see create()).
  const auto& sub = frames[0];
  if (sub.size() < 1 || *static_cast<const std::uint8_t*>(sub.data()) != 1) return true;
  const std::string_view prefix = sub.to_string_view().substr(1);
  std::size_t replayed = 0;
  for (const auto& [topic, payload] : latched) {
    if (std::string_view(topic).starts_with(prefix)) {
      send_latched(topic, payload);
      ++replayed;
    }
  }
  spdlog::debug("subscription '{}': replayed {} latched message(s)", prefix, replayed);
  return true;
}

void Broker::Impl::on_zap() {
  auto frames = recv_multipart(zap);
  // ZAP 1.0 (rfc.zeromq.org/spec/27): version, request id, domain, address, identity, mechanism, credentials...
  if (frames.size() < 6) return;
  const std::string version = frames[0].to_string();
  const std::string mechanism = frames[5].to_string();
  bool allowed = false;
  std::string who = "(no key)";
  if (mechanism == "CURVE" && frames.size() >= 7 && frames[6].size() == 32) {
    const std::string key = frames[6].to_string();
    allowed = allowed_clients.contains(key);
    char z85[41];
    zmq_z85_encode(z85, static_cast<const std::uint8_t*>(frames[6].data()), 32);
    who = z85;
  }
  if (!allowed) spdlog::warn("refused client {} from {} ({})", who, frames[3].to_string(), mechanism);
  const std::string status = allowed ? "200" : "400";
  const std::string text = allowed ? "OK" : "key not allowed";
  zap.send(zmq::buffer(version), zmq::send_flags::sndmore);
  zap.send(frames[1], zmq::send_flags::sndmore);
  zap.send(zmq::buffer(status), zmq::send_flags::sndmore);
  zap.send(zmq::buffer(text), zmq::send_flags::sndmore);
  zap.send(zmq::buffer(allowed ? who : std::string()), zmq::send_flags::sndmore);  // user id
  zap.send(zmq::message_t(), zmq::send_flags::none);                               // metadata
}

void Broker::Impl::on_monitor(PeerCounter& peers) {
  auto frames = recv_multipart(peers.monitor);
  if (frames.size() < 2 || frames[0].size() < 6) return;
  std::uint16_t event = 0;
  std::uint32_t fd = 0;
  std::memcpy(&event, frames[0].data(), 2);
  std::memcpy(&fd, static_cast<const char*>(frames[0].data()) + 2, 4);
  if (event == ZMQ_EVENT_ACCEPTED) {
    peers.peers.insert(fd);
    spdlog::info("{} joined ({} connected)", peers.role, peers.peers.size());
  } else if (event == ZMQ_EVENT_DISCONNECTED && peers.peers.erase(fd) > 0) {
    spdlog::info("{} left ({} connected)", peers.role, peers.peers.size());
  } else if (event == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH || event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL ||
             event == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL) {
    spdlog::info("{} handshake failed (event {}, value {})", peers.role, event, fd);
  }
}

void Broker::Impl::publish_stats(Clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - last_stats).count();
  bus::BrokerStats stats;
  stats.stamp_s = seconds(now);
  stats.uptime_s = std::chrono::duration<double>(now - started).count();
  stats.subscribers = static_cast<std::uint32_t>(subscribers.peers.size());
  stats.publishers = static_cast<std::uint32_t>(publishers.peers.size());
  for (auto& [topic, c] : counters) {
    bus::TopicStats t;
    t.topic = topic;
    t.messages = c.messages;
    t.bytes = c.bytes;
    t.messages_per_s = dt > 0 ? static_cast<double>(c.messages - c.messages_at_last_stats) / dt : 0.0;
    t.bytes_per_s = dt > 0 ? static_cast<double>(c.bytes - c.bytes_at_last_stats) / dt : 0.0;
    c.messages_at_last_stats = c.messages;
    c.bytes_at_last_stats = c.bytes;
    stats.topics.push_back(std::move(t));
  }
  last_stats = now;
  const auto payload = bus::encode(stats);
  const std::string topic(bus::kBrokerStatsTopic);
  backend.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
  backend.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
}

void Broker::Impl::persist(Clock::time_point now, bool force) {
  if (!dirty || !config.state_file) return;
  if (!force && now - last_persist < config.persist_min_interval) return;
  last_persist = now;
  if (const auto r = save_latched(*config.state_file, latched); !r) {
    spdlog::error("cannot persist the latched state: {}", r.error());  // retried on the next change
    return;
  }
  dirty = false;
  persisted_estop_engaged = estop_engaged(latched);
}

Result<std::unique_ptr<Broker>> Broker::create(const BrokerConfig& config) {
  using R = Result<std::unique_ptr<Broker>>;
  auto impl = std::make_unique<Impl>();
  impl->config = config;
  try {
    if (config.state_file) {
      auto loaded = load_latched(*config.state_file);
      if (!loaded) return R::failure(loaded.error());
      for (auto& [topic, payload] : loaded.value()) {
        // A state file written before the cache validated may hold junk: it is not served.
        if (latched_slot(topic) < 0) {
          spdlog::warn("{}: dropped '{}': not a latched topic", *config.state_file, topic);
        } else if (const auto d = bus::decode_message(topic, payload); !d) {
          spdlog::warn("{}: dropped '{}': {}", *config.state_file, topic, d.error().message());
        } else {
          impl->latched[topic] = std::move(payload);
        }
      }
      spdlog::info("loaded {} latched message(s) from {}", impl->latched.size(), *config.state_file);
    }
    // The e-stop: as it was set when the broker restarts quickly (a crash; robots resume once poses
    // flow again), engaged otherwise (the lab powering up: robots must not drive off until an operator
    // resumes). The seq moves past the stored one so a robot that echoes seqs shows it got this message.
    std::optional<bus::EstopCmd> stored;
    if (const auto it = impl->latched.find(bus::kEstopTopic); it != impl->latched.end()) {
      if (auto old = bus::decode<bus::EstopCmd>(it->second)) stored = old.value();
    }
    bool recent = false;
    if (config.state_file && config.estop_resume_window.count() > 0) {
      std::error_code ec;
      const auto written = std::filesystem::last_write_time(*config.state_file, ec);
      recent = !ec && std::filesystem::file_time_type::clock::now() - written <= config.estop_resume_window;
    }
    const bool engaged = !(stored && recent && !stored->engaged);
    const std::uint64_t estop_seq = stored ? stored->seq + 1 : 0;
    impl->latched[std::string(bus::kEstopTopic)] = bus::encode(bus::EstopCmd{estop_seq, engaged});
    if (!engaged)
      spdlog::warn("restarted within {} s of the last state: e-stop stays released",
                   config.estop_resume_window.count());
    impl->dirty = true;

    for (zmq::socket_t* s : {&impl->frontend, &impl->backend}) {
      s->set(zmq::sockopt::linger, 0);
      if (config.curve) {
        s->set(zmq::sockopt::curve_server, 1);
        s->set(zmq::sockopt::curve_secretkey, config.curve->secret_z85);
        s->set(zmq::sockopt::zap_domain, "jetswarm");
      }
    }
    if (config.curve) {
      auto pub = bus::public_key_of(config.curve->secret_z85);
      if (!pub) return R::failure("CURVE secret key: " + pub.error());
      impl->public_key = pub.value();
      for (const auto& k : config.curve->allowed_public_z85) {
        std::uint8_t raw[32];
        if (k.size() != 40 || !zmq_z85_decode(raw, k.c_str()))
          return R::failure("allowed client key '" + k + "' is not Z85");
        impl->allowed_clients.insert(std::string(reinterpret_cast<const char*>(raw), 32));
      }
      // The ZAP endpoint is fixed by the spec, one per context: the broker owns its context.
      impl->zap.bind("inproc://zeromq.zap.01");
    }
    impl->frontend.set(zmq::sockopt::rcvhwm, config.publisher_hwm);
    impl->frontend.set(zmq::sockopt::maxmsgsize, config.max_message_bytes);
    impl->backend.set(zmq::sockopt::sndhwm, config.subscriber_hwm);
    impl->backend.set(zmq::sockopt::xpub_verbose, 1);

    const auto monitor = [&](zmq::socket_t& s, PeerCounter& peers, const char* name) {
      const std::string ep = std::string("inproc://monitor-") + name;
      const int events = ZMQ_EVENT_ACCEPTED | ZMQ_EVENT_DISCONNECTED | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH |
                         ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL;
      if (zmq_socket_monitor(s.handle(), ep.c_str(), events) != 0) throw zmq::error_t();
      peers.monitor.connect(ep);
    };
    monitor(impl->frontend, impl->publishers, "frontend");
    monitor(impl->backend, impl->subscribers, "backend");

    try {
      impl->frontend.bind(config.frontend);
    } catch (const zmq::error_t& e) {
      return R::failure("cannot bind the frontend to '" + config.frontend + "': " + e.what());
    }
    try {
      impl->backend.bind(config.backend);
    } catch (const zmq::error_t& e) {
      return R::failure("cannot bind the backend to '" + config.backend + "': " + e.what());
    }
    impl->frontend_endpoint = impl->frontend.get(zmq::sockopt::last_endpoint);
    impl->backend_endpoint = impl->backend.get(zmq::sockopt::last_endpoint);
    // XSUB starts with no subscriptions: ask publishers for everything, so statistics and the
    // last-value cache see every topic even before anyone subscribes. Subscribers' own
    // subscriptions then only matter to the backend's filtering.
    const std::uint8_t all = 1;
    impl->frontend.send(zmq::buffer(&all, 1));
    // Written once now, so a state file that cannot be written is the operator's error at start,
    // not a log line at the first command.
    if (config.state_file) {
      if (const auto r = save_latched(*config.state_file, impl->latched); !r)
        return R::failure("cannot write the state file: " + r.error());
      impl->dirty = false;
      impl->persisted_estop_engaged = engaged;
    }
  } catch (const zmq::error_t& e) {
    return R::failure(std::string("ZeroMQ: ") + e.what());
  }
  return std::unique_ptr<Broker>(new Broker(std::move(impl)));
}

Broker::Broker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Broker::~Broker() {
  // Monitors must stop before their sockets close.
  zmq_socket_monitor(impl_->frontend.handle(), nullptr, 0);
  zmq_socket_monitor(impl_->backend.handle(), nullptr, 0);
}

void Broker::run(const std::atomic<bool>& stop) {
  auto& m = *impl_;
  spdlog::info("routing: publishers -> {} , subscribers -> {}{}", m.frontend_endpoint, m.backend_endpoint,
               m.config.curve ? " (CURVE on)" : "");
  std::vector<zmq::pollitem_t> items = {
      {m.frontend.handle(), 0, ZMQ_POLLIN, 0},
      {m.backend.handle(), 0, ZMQ_POLLIN, 0},
      {m.publishers.monitor.handle(), 0, ZMQ_POLLIN, 0},
      {m.subscribers.monitor.handle(), 0, ZMQ_POLLIN, 0},
      {m.zap.handle(), 0, ZMQ_POLLIN, 0},
  };
  while (!stop.load()) {
    try {
      zmq::poll(items, std::chrono::milliseconds(20));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;  // a signal: the loop condition decides
      throw;
    }
    // Bounded batches so the subscription side and the stats timer are never starved by a flood.
    if (items[1].revents & ZMQ_POLLIN) {
      for (int i = 0; i < 1000 && m.on_backend(); ++i) {
      }
    }
    if (items[0].revents & ZMQ_POLLIN) {
      for (int i = 0; i < 1000 && m.on_frontend(); ++i) {
      }
    }
    if (items[2].revents & ZMQ_POLLIN) m.on_monitor(m.publishers);
    if (items[3].revents & ZMQ_POLLIN) m.on_monitor(m.subscribers);
    if (items[4].revents & ZMQ_POLLIN) m.on_zap();
    const auto now = Clock::now();
    if (now - m.last_stats >= m.config.stats_period) m.publish_stats(now);
    m.persist(now, false);
  }
  m.persist(Clock::now(), true);
  spdlog::info("stopped");
}

const std::string& Broker::frontend_endpoint() const { return impl_->frontend_endpoint; }
const std::string& Broker::backend_endpoint() const { return impl_->backend_endpoint; }
const std::string& Broker::public_key() const { return impl_->public_key; }

}  // namespace jetswarm::broker

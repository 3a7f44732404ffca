// Which connections a socket has made: a ZeroMQ socket monitor (ZMQ_EVENT_CONNECTED) read without waiting.
// A connection's event is queued before its handshake starts, so before any message it carries can be read:
// read the watch before each message and a message read after made() said false did not come over a
// connection made since. What a robot needs after a broker comes back (docs/SAFETY.md, "reconnection").
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <zmq.hpp>

namespace jetswarm::bus {

class ConnectionWatch {
 public:
  ConnectionWatch(zmq::context_t& context, zmq::socket_t& watched);
  ~ConnectionWatch();
  ConnectionWatch(const ConnectionWatch&) = delete;
  ConnectionWatch& operator=(const ConnectionWatch&) = delete;

  /// Takes the queued events; true if a connection was made since the last call.
  bool made();
  std::uint64_t connections() const { return connections_; }

 private:
  zmq::socket_t& watched_;
  zmq::socket_t events_;
  std::uint64_t connections_ = 0;
};

}  // namespace jetswarm::bus

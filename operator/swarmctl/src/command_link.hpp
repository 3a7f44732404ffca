// swarmctl's command socket, for the commands it delivers (deliver.cpp) and the velocity steps it streams
// (drive.cpp).
#pragma once

#include <string>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/messages.hpp"

namespace jetswarm::swarmctl {

// The command socket: an XPUB connected to the broker's frontend (which subscribes to everything).
// Unlike a PUB it tells when that subscription has arrived, i.e. from when a copy is delivered rather
// than dropped: the first copy goes out at that moment, with no fixed settling wait.
class CommandLink {
 public:
  CommandLink(zmq::context_t& ctx, const std::string& endpoint) : socket_(ctx, zmq::socket_type::xpub) {
    bus::apply_options(socket_, bus::SocketOptions{});
    const auto endpoints = bus::split_endpoints(endpoint);
    if (endpoints.size() > 1) socket_.set(zmq::sockopt::immediate, 1);  // as bus::Publisher: no stale queue
    for (const auto& one : endpoints) socket_.connect(one);             // several brokers: each
  }
  /// True once a broker's subscription arrived (reads what it sent without blocking); with several brokers
  /// the first one's: the others get the copies repeated until every robot confirms.
  bool ready() {
    zmq::message_t m;
    while (socket_.recv(m, zmq::recv_flags::dontwait))
      if (m.size() >= 1 && static_cast<const char*>(m.data())[0] == 1) ready_ = true;
    return ready_;
  }
  void publish(const bus::Message& cmd) {
    const std::string topic = bus::topic_of(cmd);
    const bus::Buffer payload = bus::encode(cmd);
    if (socket_.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait))
      socket_.send(zmq::buffer(payload.data(), payload.size()), zmq::send_flags::dontwait);
  }
  zmq::socket_t& socket() { return socket_; }

 private:
  zmq::socket_t socket_;
  bool ready_ = false;
};

}  // namespace jetswarm::swarmctl

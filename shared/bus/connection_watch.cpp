#include "jetswarm/bus/connection_watch.hpp"

#include <cstring>

namespace jetswarm::bus {

namespace {
std::string monitor_address() {
  static std::atomic<std::uint64_t> next{0};
  return "inproc://jetswarm-connection-watch-" + std::to_string(next++);
}
}  // namespace

ConnectionWatch::ConnectionWatch(zmq::context_t& context, zmq::socket_t& watched)
    : watched_(watched), events_(context, zmq::socket_type::pair) {
  const std::string address = monitor_address();
  // The monitor binds its PAIR end when asked; ours connects after (inproc: bind first).
  if (zmq_socket_monitor(watched_.handle(), address.c_str(), ZMQ_EVENT_CONNECTED) != 0) throw zmq::error_t();
  events_.set(zmq::sockopt::linger, 0);
  events_.connect(address);
}

ConnectionWatch::~ConnectionWatch() { (void)zmq_socket_monitor(watched_.handle(), nullptr, 0); }

bool ConnectionWatch::made() {
  bool any = false;
  zmq::message_t frame;
  // Each event is two frames: [uint16 event, uint32 value] and the endpoint.
  while (events_.recv(frame, zmq::recv_flags::dontwait)) {
    const bool first = frame.size() >= sizeof(std::uint16_t);
    std::uint16_t event = 0;
    if (first) std::memcpy(&event, frame.data(), sizeof event);
    while (frame.more() && events_.recv(frame, zmq::recv_flags::dontwait)) {
    }
    if (first && event == ZMQ_EVENT_CONNECTED) {
      ++connections_;
      any = true;
    }
  }
  return any;
}

}  // namespace jetswarm::bus

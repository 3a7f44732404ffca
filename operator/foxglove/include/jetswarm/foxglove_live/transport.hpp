// swarm-foxglove's WebSocket transport: websocketpp (Debian's libwebsocketpp-dev) on standalone Asio,
// behind an interface of plain types. websocketpp 0.8 does not compile as C++20, so its one translation
// unit (src/transport.cpp) is built as C++17 and this header stays C++17 too.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace jetswarm::foxglove_live {

using ClientId = std::uint64_t;

/// What a client asked for in its opening handshake.
struct Handshake {
  std::string resource;                   // the path and query, e.g. "/?token=..."
  std::string authorization;              // the Authorization header ("" when none)
  std::vector<std::string> subprotocols;  // Sec-WebSocket-Protocol, in the client's order
  std::string remote;                     // the peer's address, for the log
};

/// The answer to a handshake: accept (with the subprotocol to select) or refuse with an HTTP status.
struct Verdict {
  bool accept = false;
  std::string subprotocol;
  int status = 400;
  std::string reason;
};

/// Called on the transport's io thread, never concurrently.
struct TransportHandlers {
  std::function<Verdict(const Handshake&)> validate;
  std::function<void(ClientId, const std::string& remote)> on_open;
  std::function<void(ClientId, const std::string& text)> on_text;
  std::function<void(ClientId)> on_binary;
  /// A ping from the client; true to answer it with a pong (unset: always).
  std::function<bool(ClientId)> on_ping;
  std::function<void(ClientId)> on_pong;
  /// `refused` names what the transport itself refused from the client ("" when it just closed),
  /// e.g. a message over max_message_bytes.
  std::function<void(ClientId, const std::string& refused)> on_close;
};

/// What one connection may cost.
struct TransportLimits {
  /// > 0 fixes each connection's kernel send buffer (SO_SNDBUF, which Linux doubles and then no longer
  /// grows), so what a client that does not read holds in the kernel is bounded too.
  int send_buffer_bytes = 0;
  /// A longer message from a client is refused as its header arrives, before its payload is read or
  /// stored, and the connection closed (1009, message too big).
  std::size_t max_message_bytes = 64 * 1024;
};

class Transport {
 public:
  Transport();
  ~Transport();
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  /// Binds host:port (port 0: any free one) and starts accepting; the error message when it cannot.
  std::optional<std::string> listen(const std::string& host, int port, TransportHandlers handlers,
                                    TransportLimits limits = {});
  /// The bound port.
  int port() const;
  /// Runs the io loop on the calling thread until stop().
  void run();
  /// Runs `f` on the io thread (from any thread; never waits for it).
  void post(std::function<void()> f);
  /// Stops the io loop (from any thread).
  void stop();

  // On the io thread only:
  /// Queues a text or binary frame for `client`; false when it is gone.
  bool send_text(ClientId client, const std::string& text);
  bool send_binary(ClientId client, const std::string& bytes);
  /// The bytes queued for `client` and not yet handed to its socket (0 when it is gone).
  std::size_t buffered(ClientId client) const;
  /// Closes `client`'s connection with a WebSocket close `code` and `reason`: nothing it sends after
  /// reaches a handler or gets a pong, and on_close follows once the close handshake ends (or its 1 s
  /// timeout).
  void close(ClientId client, int code, const std::string& reason);
  /// Stops accepting and closes every connection (going away).
  void shut_down();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace jetswarm::foxglove_live

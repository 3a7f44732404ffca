// The only file that includes websocketpp (built as C++17: see transport.hpp).
#include "jetswarm/foxglove_live/transport.hpp"

#include <map>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace jetswarm::foxglove_live {

namespace {
using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;
}  // namespace

struct Transport::Impl {
  WsServer ws;
  TransportHandlers handlers;
  std::map<Hdl, ClientId, std::owner_less<Hdl>> ids;
  std::map<ClientId, Hdl> hdls;
  ClientId next_id = 1;
  int port = 0;

  WsServer::connection_ptr connection(ClientId client) const {
    const auto it = hdls.find(client);
    if (it == hdls.end()) return nullptr;
    websocketpp::lib::error_code ec;
    auto con = const_cast<WsServer&>(ws).get_con_from_hdl(it->second, ec);
    return ec ? nullptr : con;
  }
  bool send(ClientId client, const std::string& data, websocketpp::frame::opcode::value op) {
    const auto con = connection(client);
    if (!con) return false;
    return !con->send(data, op);
  }
  void forget(Hdl hdl) {
    const auto it = ids.find(hdl);
    if (it == ids.end()) return;
    const ClientId id = it->second;
    hdls.erase(id);
    ids.erase(it);
    if (handlers.on_close) handlers.on_close(id, refused(hdl));
  }
  // The one close websocketpp makes of its own for what a client sent: a message over the limit.
  std::string refused(Hdl hdl) const {
    websocketpp::lib::error_code ec;
    const auto con = const_cast<WsServer&>(ws).get_con_from_hdl(hdl, ec);
    if (ec || con->get_local_close_code() != websocketpp::close::status::message_too_big) return {};
    return "a message over " + std::to_string(ws.get_max_message_size()) + " bytes (closed 1009)";
  }
  void on_message(Hdl hdl, const WsServer::message_ptr& msg) {
    const auto it = ids.find(hdl);
    if (it == ids.end()) return;
    if (msg->get_opcode() == websocketpp::frame::opcode::text) {
      if (handlers.on_text) handlers.on_text(it->second, msg->get_payload());
    } else if (handlers.on_binary) {
      handlers.on_binary(it->second);
    }
  }
  bool on_ping(Hdl hdl) {
    const auto it = ids.find(hdl);
    return it == ids.end() || !handlers.on_ping || handlers.on_ping(it->second);
  }
  void on_pong(Hdl hdl) {
    const auto it = ids.find(hdl);
    if (it != ids.end() && handlers.on_pong) handlers.on_pong(it->second);
  }
};

Transport::Transport() : impl_(std::make_unique<Impl>()) {}
Transport::~Transport() = default;

std::optional<std::string> Transport::listen(const std::string& host, int port, TransportHandlers handlers,
                                             TransportLimits limits) {
  Impl& m = *impl_;
  m.handlers = std::move(handlers);
  WsServer& ws = m.ws;
  ws.clear_access_channels(websocketpp::log::alevel::all);
  ws.clear_error_channels(websocketpp::log::elevel::all);
  websocketpp::lib::error_code ec;
  ws.init_asio(ec);
  if (ec) return "cannot start the WebSocket server: " + ec.message();
  ws.set_reuse_addr(true);
  ws.set_close_handshake_timeout(1000);
  ws.set_max_message_size(limits.max_message_bytes);
  // The opening handshake is a GET: no body, so none is read (websocketpp would store up to 32 MB).
  ws.set_max_http_body_size(0);

  const int send_buffer_bytes = limits.send_buffer_bytes;
  if (send_buffer_bytes > 0)
    ws.set_tcp_pre_init_handler([&m, send_buffer_bytes](Hdl hdl) {
      websocketpp::lib::error_code cec;
      const auto con = m.ws.get_con_from_hdl(hdl, cec);
      if (cec) return;
      asio::error_code sec;
      con->get_socket().set_option(asio::socket_base::send_buffer_size(send_buffer_bytes), sec);
    });
  ws.set_validate_handler([&m](Hdl hdl) {
    const auto con = m.ws.get_con_from_hdl(hdl);
    Handshake h;
    h.resource = con->get_resource();
    h.authorization = con->get_request_header("Authorization");
    h.subprotocols = con->get_requested_subprotocols();
    h.remote = con->get_remote_endpoint();
    const Verdict v = m.handlers.validate ? m.handlers.validate(h) : Verdict{true, "", 200, ""};
    if (!v.accept) {
      con->set_status(static_cast<websocketpp::http::status_code::value>(v.status), v.reason);
      con->set_body(v.reason + "\n");
      return false;
    }
    if (!v.subprotocol.empty()) {
      websocketpp::lib::error_code sec;
      con->select_subprotocol(v.subprotocol, sec);
      if (sec) return false;
    }
    return true;
  });
  ws.set_open_handler([&m](Hdl hdl) {
    const ClientId id = m.next_id++;
    m.ids[hdl] = id;
    m.hdls[id] = hdl;
    std::string remote;
    websocketpp::lib::error_code cec;
    if (const auto con = m.ws.get_con_from_hdl(hdl, cec); !cec) remote = con->get_remote_endpoint();
    if (m.handlers.on_open) m.handlers.on_open(id, remote);
  });
  ws.set_close_handler([&m](Hdl hdl) { m.forget(hdl); });
  ws.set_fail_handler([&m](Hdl hdl) { m.forget(hdl); });
  ws.set_message_handler([&m](Hdl hdl, WsServer::message_ptr msg) { m.on_message(hdl, msg); });
  ws.set_ping_handler([&m](Hdl hdl, const std::string&) { return m.on_ping(hdl); });
  ws.set_pong_handler([&m](Hdl hdl, const std::string&) { m.on_pong(hdl); });

  ws.listen(host, std::to_string(port), ec);
  if (ec) return "cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message();
  ws.start_accept(ec);
  if (ec) return "cannot accept on " + host + ":" + std::to_string(port) + ": " + ec.message();
  const auto local = ws.get_local_endpoint(ec);
  if (ec) return "cannot read the bound port: " + ec.message();
  m.port = local.port();
  return std::nullopt;
}

int Transport::port() const { return impl_->port; }

void Transport::run() { impl_->ws.run(); }

void Transport::post(std::function<void()> f) { asio::post(impl_->ws.get_io_service(), std::move(f)); }

void Transport::stop() { impl_->ws.stop(); }

bool Transport::send_text(ClientId client, const std::string& text) {
  return impl_->send(client, text, websocketpp::frame::opcode::text);
}

bool Transport::send_binary(ClientId client, const std::string& bytes) {
  return impl_->send(client, bytes, websocketpp::frame::opcode::binary);
}

std::size_t Transport::buffered(ClientId client) const {
  const auto con = impl_->connection(client);
  return con ? con->get_buffered_amount() : 0;
}

void Transport::close(ClientId client, int code, const std::string& reason) {
  const auto con = impl_->connection(client);
  if (!con) return;
  websocketpp::lib::error_code ec;
  con->close(static_cast<websocketpp::close::status::value>(code), reason, ec);
}

void Transport::shut_down() {
  Impl& m = *impl_;
  websocketpp::lib::error_code ec;
  if (m.ws.is_listening()) m.ws.stop_listening(ec);
  for (const auto& [id, hdl] : m.hdls) m.ws.close(hdl, websocketpp::close::status::going_away, "server stopping", ec);
}

}  // namespace jetswarm::foxglove_live

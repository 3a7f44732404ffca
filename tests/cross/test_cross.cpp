// What the static aarch64 swarm-fw relies on beyond the firmware's own unit tests: CurveZMQ from libzmq's
// built-in tweetnacl (no libsodium in the cross build), and broker names resolved without NSS.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <unistd.h>
#include <zmq.h>

#include <cstdio>
#include <fstream>
#include <string>
#include <zmq.hpp>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/fw/static_endpoint.hpp"

using jetswarm::fw::resolve_endpoint_host;

namespace {
std::string write_hosts(const std::string& text) {
  char path[] = "/tmp/jetswarm-hosts-XXXXXX";
  const int fd = mkstemp(path);
  REQUIRE(fd >= 0);
  ::close(fd);
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST_CASE("given this libzmq, CURVE is built in") { CHECK(zmq_has("curve") == 1); }

TEST_CASE("given CURVE keys on both ends, a message crosses loopback encrypted and authenticated") {
  const auto server = jetswarm::bus::generate_keypair();
  const auto client = jetswarm::bus::generate_keypair();
  REQUIRE(server.ok());
  REQUIRE(client.ok());
  zmq::context_t ctx(1);
  zmq::socket_t push(ctx, zmq::socket_type::push);
  push.set(zmq::sockopt::curve_server, 1);
  push.set(zmq::sockopt::curve_secretkey, server->secret_z85);
  push.set(zmq::sockopt::linger, 0);
  push.bind("tcp://127.0.0.1:*");
  const std::string endpoint = push.get(zmq::sockopt::last_endpoint);

  zmq::socket_t pull(ctx, zmq::socket_type::pull);
  pull.set(zmq::sockopt::curve_serverkey, server->public_z85);
  pull.set(zmq::sockopt::curve_publickey, client->public_z85);
  pull.set(zmq::sockopt::curve_secretkey, client->secret_z85);
  pull.set(zmq::sockopt::rcvtimeo, 5000);  // bounded: qemu is slow, a handshake is well under a second
  pull.set(zmq::sockopt::linger, 0);
  pull.connect(endpoint);

  push.send(zmq::str_buffer("pose"), zmq::send_flags::none);
  zmq::message_t got;
  REQUIRE(pull.recv(got, zmq::recv_flags::none));
  CHECK(got.to_string() == "pose");
}

TEST_CASE("given an IP address or a wildcard, the endpoint is unchanged") {
  CHECK(resolve_endpoint_host("tcp://192.168.1.10:5556", "/nonexistent").value() == "tcp://192.168.1.10:5556");
  CHECK(resolve_endpoint_host("tcp://*:5556", "/nonexistent").value() == "tcp://*:5556");
  CHECK(resolve_endpoint_host("tcp://[::1]:5556", "/nonexistent").value() == "tcp://[::1]:5556");
  CHECK(resolve_endpoint_host("ipc:///tmp/x", "/nonexistent").value() == "ipc:///tmp/x");
}

TEST_CASE("given a name in the hosts file, its IPv4 address replaces it") {
  const auto hosts = write_hosts(
      "127.0.0.1 localhost\n"
      "# 10.0.0.9 camera-pc\n"
      "fe80::1 camera-pc6\n"
      "192.168.7.2   lab-pc camera-pc  # the camera PC\n");
  CHECK(resolve_endpoint_host("tcp://camera-pc:5556", hosts).value() == "tcp://192.168.7.2:5556");
  CHECK(resolve_endpoint_host("tcp://CAMERA-PC:5557", hosts).value() == "tcp://192.168.7.2:5557");
  CHECK(resolve_endpoint_host("tcp://camera-pc6:5557", hosts).value() == "tcp://[fe80::1]:5557");
  std::remove(hosts.c_str());
}

TEST_CASE("given a name not in the hosts file, the error says why and what to do") {
  const auto hosts = write_hosts("127.0.0.1 localhost\n");
  const auto r = resolve_endpoint_host("tcp://camera-pc.local:5556", hosts);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message.find("'camera-pc.local'") != std::string::npos);
  CHECK(r.error().message.find("mDNS") != std::string::npos);
  CHECK(r.error().message.find("IP address") != std::string::npos);
  std::remove(hosts.c_str());
}

TEST_CASE("given how it was linked, statically_linked says so") {
#ifdef JETSWARM_EXPECT_STATIC
  CHECK(jetswarm::fw::statically_linked());
#else
  CHECK_FALSE(jetswarm::fw::statically_linked());
#endif
}

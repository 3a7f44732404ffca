#include "jetswarm/foxglove_live/cli.hpp"

#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <exception>
#include <thread>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/checks/cli.hpp"
#include "jetswarm/dashboard/listen.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"

namespace jetswarm::foxglove_live {
namespace {

// Serves until SIGINT or SIGTERM (taken by a thread of their own, which stops the server).
int serve(const ServerOptions& o) {
  const sigset_t signals = dashboard::block_stop_signals();
  Server server(o);
  try {
    if (auto r = server.start(); !r) {
      std::fprintf(stderr, "swarm-foxglove: %s\n", r.error().message.c_str());
      return kExitFailed;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swarm-foxglove: %s\n", e.what());
    return kExitFailed;
  }
  std::printf("url %s\n", dashboard::server_url("ws", o.host, server.port()).c_str());
  std::fflush(stdout);
  if (!dashboard::is_loopback_host(o.host)) {
    if (!o.access.token)
      spdlog::warn("serving on {} without a token: anyone who reaches the port watches the swarm", o.host);
    spdlog::warn("serving on {} without TLS: the token crosses the network in clear", o.host);
  }
  dashboard::serve_until_signal(
      signals,
      [&](int sig) {
        spdlog::info("signal {}: stopping", sig);
        server.stop();
      },
      [&] { server.wait(); });
  const auto s = server.stats();
  spdlog::info(
      "stopped: {} bus messages read, {} Foxglove messages published, {} frames sent, {} skipped, {} clients closed "
      "for what they sent",
      s.bus_messages, s.published, s.sent, s.skipped, s.refused);
  return kExitOk;
}

}  // namespace

jetswarm::Result<ServerOptions> server_options(CliArgs args) {
  using R = jetswarm::Result<ServerOptions>;
  ServerOptions& o = args.server;
  const auto listen = dashboard::parse_listen(args.listen);
  if (!listen) return R::failure("--listen '" + args.listen + "' is not HOST:PORT (e.g. 127.0.0.1:8765)");
  o.host = listen->host;
  o.port = listen->port;
  o.max_buffered_bytes = static_cast<std::size_t>(args.max_buffered_kib) * 1024;
  auto token = dashboard::choose_token(args.token_file, args.token_given, args.token, args.no_token);
  if (!token) return R::failure(token.error());
  o.access.token = token.value();
  o.access.protect_watch = true;  // every connection only watches: a token guards them all
  if (args.curve_secret_file.empty() != args.curve_server_key_file.empty())
    return R::failure("CURVE needs both --curve-secret and --curve-server-key");
  if (!args.curve_secret_file.empty()) {
    bus::CurveClientKeys keys;
    const auto secret = bus::read_key_file(args.curve_secret_file);
    if (!secret) return R::failure(secret.error());
    const auto pub = bus::public_key_of(secret.value());
    if (!pub) return R::failure(args.curve_secret_file + ": " + pub.error().message);
    const auto server = bus::read_key_file(args.curve_server_key_file);
    if (!server) return R::failure(server.error());
    keys.secret_z85 = secret.value();
    keys.public_z85 = pub.value();
    keys.server_public_z85 = server.value();
    o.curve = keys;
  }
  return o;
}

void add_foxglove_options(CLI::App& app, CliContext& ctx) {
  auto& a = ctx.args;
  auto& o = a.server;
  app.add_option("--backend", o.backend, "the broker's backend (every topic is read there)")->capture_default_str();
  app.add_option("--listen", a.listen, "HOST:PORT to serve on; port 0 picks a free one")->capture_default_str();
  auto* tf = app.add_option("--token-file", a.token_file, "file whose first line is the token every connection needs");
  auto* tk = app.add_option("--token", a.token, "the token itself (visible in ps: prefer --token-file)");
  auto* nt = app.add_flag("--no-token", a.no_token, "no token: anyone who reaches the port watches the swarm");
  tf->excludes(tk)->excludes(nt);
  tk->excludes(nt);
  app.add_option("--curve-secret", a.curve_secret_file, "this client's CURVE secret key file (with a CURVE broker)");
  app.add_option("--curve-server-key", a.curve_server_key_file, "the broker's CURVE public key file");
  app.add_option("--max-hz", o.max_hz, "most messages a second per channel")
      ->check(checks::finite_in(1.0, 60.0))
      ->capture_default_str();
  app.add_option("--max-clients", o.max_clients, "connections served at once (more get 503)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--max-buffered-kib", a.max_buffered_kib,
                 "a client's data not yet written to its socket, KiB, above which its messages are skipped")
      ->check(CLI::Range(16, 65536))
      ->capture_default_str();
  app.add_option("--log-level", a.log_level, "trace, debug, info, warn, error or off")->capture_default_str();
  ctx.action = [&ctx, tk] {
    if (!setup_logging("swarm-foxglove", ctx.args.log_level)) {
      std::fprintf(stderr, "swarm-foxglove: unknown --log-level '%s'\n", ctx.args.log_level.c_str());
      return kExitBadInput;
    }
    ctx.args.token_given = tk->count() > 0;
    const auto options = server_options(ctx.args);
    if (!options) {
      std::fprintf(stderr, "swarm-foxglove: %s\n", options.error().message.c_str());
      return kExitBadInput;
    }
    return serve(options.value());
  };
}

}  // namespace jetswarm::foxglove_live

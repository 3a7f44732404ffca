#include "jetswarm/dashboard/cli.hpp"

#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <exception>
#include <thread>

#include "jetswarm/checks/cli.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"

namespace jetswarm::dashboard {
namespace {

// A number option within [lo, hi] (NaN refused), its default shown in --help.
void add_number(CLI::App& app, const std::string& name, double& value, const std::string& help, double lo, double hi) {
  app.add_option(name, value, help)->check(checks::finite_in(lo, hi))->capture_default_str();
}

// Serves until SIGINT or SIGTERM.
int serve(const ServerOptions& o) {
  const sigset_t signals = block_stop_signals();
  Server server(o);
  try {
    if (auto r = server.start(); !r) {
      std::fprintf(stderr, "swarm-dashboard: %s\n", r.error().message.c_str());
      return kExitFailed;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swarm-dashboard: %s\n", e.what());
    return kExitFailed;
  }
  std::printf("url %s\n", server_url("http", o.host, server.port()).c_str());
  std::fflush(stdout);
  if (!o.access.token) spdlog::warn("no access token: anyone who can open the page commands the swarm");
  if (!is_loopback_host(o.host))
    spdlog::warn("serving on {} without TLS: the token crosses the network in clear", o.host);
  serve_until_signal(
      signals,
      [&](int sig) {
        spdlog::info("signal {}: stopping", sig);
        server.stop();
      },
      [&] { server.wait(); });
  return kExitOk;
}

}  // namespace

jetswarm::Result<ServerOptions> server_options(CliArgs args) {
  using R = jetswarm::Result<ServerOptions>;
  ServerOptions& o = args.server;
  const auto listen = parse_listen(args.listen);
  if (!listen) return R::failure("--listen '" + args.listen + "' is not HOST:PORT (e.g. 127.0.0.1:8080)");
  o.host = listen->host;
  o.port = listen->port;
  o.limits.offset_d_m = o.live.offset_d_m;
  auto token = choose_token(args.token_file, args.token_given, args.token, args.no_token);
  if (!token) return R::failure(token.error());
  o.access.token = token.value();
  if (o.access.protect_watch && !o.access.token) return R::failure("--protect-watch needs a token");
  return o;
}

void add_dashboard_options(CLI::App& app, CliContext& ctx) {
  auto& a = ctx.args;
  auto& o = a.server;
  app.add_option("--frontend", o.frontend,
                 "the broker's frontend (commands are published there); several brokers: a comma-separated list")
      ->capture_default_str()
      ->check(checks::endpoints());
  app.add_option("--backend", o.backend,
                 "the broker's backend (everything shown is read there); several brokers: a comma-separated list")
      ->capture_default_str()
      ->check(checks::endpoints());
  app.add_option("--listen", a.listen, "HOST:PORT to serve on; port 0 picks a free one")->capture_default_str();
  auto* tf = app.add_option("--token-file", a.token_file, "file whose first line is the access token");
  auto* tk = app.add_option("--token", a.token, "the access token itself (visible in ps: prefer --token-file)");
  auto* nt = app.add_flag("--no-token", a.no_token, "no token at all: anyone who can open the page commands the swarm");
  tf->excludes(tk)->excludes(nt);
  tk->excludes(nt);
  app.add_flag("--protect-watch", o.access.protect_watch, "the live view needs the token too");
  app.add_option("--max-streams", o.max_streams, "open live views allowed at once (more get 503)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option(
         "--max-connections", o.max_connections,
         "connections open at once; at the limit the longest-silent one is closed (silent ones close after 2 s)")
      ->check(CLI::Range(16, 65536))
      ->capture_default_str();
  add_number(app, "--stream-hz", o.stream_hz, "most updates a second per live view", 1.0, 60.0);
  add_number(app, "--max-speed", o.limits.max_speed_mps, "fastest goal or path speed accepted, m/s", 0.01, 10.0);
  add_number(app, "--offset-d", o.live.offset_d_m, "the robots' offset point d, m (their offset_d_m)", 0.001, 1.0);
  add_number(app, "--safety-margin", o.live.safety_margin_m, "drawn around each obstacle, m (avoidance radius)", 0.0,
             5.0);
  add_number(app, "--confirm-timeout", o.commands.timeout_s, "seconds a command is repeated awaiting confirmation", 0.5,
             60.0);
  app.add_option("--log-level", a.log_level, "trace, debug, info, warn, error or off")->capture_default_str();
  ctx.action = [&ctx, tk] {
    if (!setup_logging("swarm-dashboard", ctx.args.log_level)) {
      std::fprintf(stderr, "swarm-dashboard: unknown --log-level '%s'\n", ctx.args.log_level.c_str());
      return kExitBadInput;
    }
    ctx.args.token_given = tk->count() > 0;
    const auto options = server_options(ctx.args);
    if (!options) {
      std::fprintf(stderr, "swarm-dashboard: %s\n", options.error().message.c_str());
      return kExitBadInput;
    }
    return serve(options.value());
  };
}

}  // namespace jetswarm::dashboard

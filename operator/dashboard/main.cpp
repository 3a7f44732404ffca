// swarm-dashboard: the operator's web page. Parses options, reads the token, runs the server.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <thread>

#include "jetswarm/checks/cli.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/dashboard/server.hpp"
#include "jetswarm/log.hpp"

using namespace jetswarm;

namespace {

// host:port, [v6]:port, or :port (loopback).
bool parse_listen(const std::string& text, std::string& host, int& port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) return false;
  host = text.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  if (host.empty()) host = "127.0.0.1";
  try {
    std::size_t used = 0;
    port = std::stoi(text.substr(colon + 1), &used);
    return used == text.size() - colon - 1 && port >= 0 && port <= 65535;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-dashboard: the operator's web page for the swarm, served from the camera PC.\n"
      "It reads the bus through swarm-broker and sends the operator's commands, repeated until every robot\n"
      "confirms them. Every command except the e-stop needs the access token.\n"
      "Example:\n"
      "  head -c 24 /dev/urandom | base64 > ~/.jetswarm-token && chmod 600 ~/.jetswarm-token\n"
      "  swarm-dashboard --token-file ~/.jetswarm-token           (then open http://127.0.0.1:8080/)\n"
      "  swarm-dashboard --token-file T --listen 0.0.0.0:8080     (the lab network: read docs/DASHBOARD.md)"};
  dashboard::ServerOptions o;
  std::string listen = "127.0.0.1:8080";
  std::string token_file;
  std::string token;
  bool no_token = false;
  std::string log_level = "info";
  app.add_option("--frontend", o.frontend, "the broker's frontend (commands are published there)")
      ->capture_default_str();
  app.add_option("--backend", o.backend, "the broker's backend (everything shown is read there)")
      ->capture_default_str();
  app.add_option("--listen", listen, "HOST:PORT to serve on; port 0 picks a free one")->capture_default_str();
  auto* tf = app.add_option("--token-file", token_file, "file whose first line is the access token");
  auto* tk = app.add_option("--token", token, "the access token itself (visible in ps: prefer --token-file)");
  auto* nt = app.add_flag("--no-token", no_token, "no token at all: anyone who can open the page commands the swarm");
  tf->excludes(tk)->excludes(nt);
  tk->excludes(nt);
  app.add_flag("--protect-watch", o.access.protect_watch, "the live view needs the token too");
  app.add_option("--max-streams", o.max_streams, "open live views allowed at once (more get 503)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--max-connections", o.max_connections,
                 "connections served at once, a thread each (idle ones close after 2 s)")
      ->check(CLI::Range(16, 65536))
      ->capture_default_str();
  app.add_option("--stream-hz", o.stream_hz, "most updates a second per live view")
      ->check(checks::finite_in(1.0, 60.0))
      ->capture_default_str();
  app.add_option("--max-speed", o.limits.max_speed_mps, "fastest goal or path speed accepted, m/s")
      ->check(checks::finite_in(0.01, 10.0))
      ->capture_default_str();
  app.add_option("--offset-d", o.live.offset_d_m, "the robots' offset point d, m (their offset_d_m)")
      ->check(checks::finite_in(0.001, 1.0))
      ->capture_default_str();
  app.add_option("--safety-margin", o.live.safety_margin_m, "drawn around each obstacle, m (avoidance radius)")
      ->check(checks::finite_in(0.0, 5.0))
      ->capture_default_str();
  app.add_option("--confirm-timeout", o.commands.timeout_s, "seconds a command is repeated awaiting confirmation")
      ->check(checks::finite_in(0.5, 60.0))
      ->capture_default_str();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")->capture_default_str();
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;

  if (!setup_logging("swarm-dashboard", log_level)) {
    std::fprintf(stderr, "swarm-dashboard: unknown --log-level '%s'\n", log_level.c_str());
    return 2;
  }
  if (!parse_listen(listen, o.host, o.port)) {
    std::fprintf(stderr, "swarm-dashboard: --listen '%s' is not HOST:PORT (e.g. 127.0.0.1:8080)\n", listen.c_str());
    return 2;
  }
  o.limits.offset_d_m = o.live.offset_d_m;
  if (!token_file.empty()) {
    auto t = dashboard::read_token_file(token_file);
    if (!t) {
      std::fprintf(stderr, "swarm-dashboard: %s\n", t.error().c_str());
      return 2;
    }
    o.access.token = t.value();
  } else if (*tk) {
    auto t = dashboard::check_token(token, "--token");
    if (!t) {
      std::fprintf(stderr, "swarm-dashboard: %s\n", t.error().c_str());
      return 2;
    }
    o.access.token = t.value();
  } else if (!no_token) {
    std::fprintf(stderr, "swarm-dashboard: give --token-file FILE (or --token, or --no-token on a bench)\n");
    return 2;
  }
  if (o.access.protect_watch && !o.access.token) {
    std::fprintf(stderr, "swarm-dashboard: --protect-watch needs a token\n");
    return 2;
  }

  // Signals are taken by a thread of their own, which stops the server.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  dashboard::Server server(o);
  try {
    if (auto r = server.start(); !r) {
      std::fprintf(stderr, "swarm-dashboard: %s\n", r.error().c_str());
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "swarm-dashboard: %s\n", e.what());
    return 1;
  }
  const bool v6 = o.host.find(':') != std::string::npos;
  std::printf("url http://%s%s%s:%d/\n", v6 ? "[" : "", o.host.c_str(), v6 ? "]" : "", server.port());
  std::fflush(stdout);
  if (!o.access.token) spdlog::warn("no access token: anyone who can open the page commands the swarm");
  if (o.host != "127.0.0.1" && o.host != "localhost" && o.host != "::1")
    spdlog::warn("serving on {} without TLS: the token crosses the network in clear", o.host);

  std::thread signal_thread([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    spdlog::info("signal {}: stopping", sig);
    server.stop();
  });
  server.wait();  // returns once the signal thread has stopped the server
  signal_thread.join();
  return 0;
}

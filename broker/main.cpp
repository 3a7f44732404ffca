// swarm-broker: routes every jetswarm topic between publishers and subscribers (see --help).
#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm/bus/curve.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/stop_signal.hpp"

namespace {
bool valid_log_level(const std::string& level) {
  return spdlog::level::from_str(level) != spdlog::level::off || level == "off";
}

/// A public key file given as the secret (any 40-character Z85 string is a valid key, so the broker
/// would start, and no client could connect): keygen's PREFIX.pub, or a file with its header.
std::optional<std::string> looks_like_public_key(const std::string& path) {
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (path.ends_with(".pub") || text.find("CURVE public key") != std::string::npos)
    return path + ": this is a public key; --curve-secret takes the secret key ('keygen' writes it to PREFIX.key)";
  return std::nullopt;
}

int fail(const std::string& message) {
  std::cerr << "swarm-broker: " << message << "\n";
  return 1;
}
}  // namespace

int main(int argc, char** argv) {
  using jetswarm::broker::BrokerConfig;
  BrokerConfig config;
  std::string config_file, state_file, curve_secret_file, allowed_file, log_level = "info", keygen_out;
  bool print_endpoints = false;

  CLI::App app{
      "swarm-broker: the jetswarm message broker.\n"
      "Publishers (swarm-vision, swarm-sim, swarm-fw, swarmctl) connect to the frontend; subscribers\n"
      "connect to the backend. Topics are routed by prefix without decoding. The latest cmd/* and\n"
      "obstacles messages are cached and replayed to every new subscriber (and kept in --state across\n"
      "restarts); cmd/estop is always served ENGAGED after start until an operator resumes.\n"
      "Per-topic counts are published on stats/broker once a second. Protocol: docs/PROTOCOL.md.\n"
      "Examples:\n"
      "  swarm-broker                                   # tcp://*:5555 (frontend) and tcp://*:5556 (backend)\n"
      "  swarm-broker --state /var/lib/jetswarm/broker.state\n"
      "  swarm-broker keygen --out broker               # writes broker.pub and broker.key\n"
      "  swarm-broker --curve-secret broker.key --allowed-clients clients.txt"};
  app.add_option("--config", config_file,
                 "TOML file with any of: frontend, backend, state, curve_secret, allowed_clients, subscriber_hwm, "
                 "publisher_hwm, log_level (command-line options override it)")
      ->check(CLI::ExistingFile);
  app.add_option("--frontend", config.frontend, "endpoint publishers connect to")->capture_default_str();
  app.add_option("--backend", config.backend, "endpoint subscribers connect to")->capture_default_str();
  app.add_option("--state", state_file, "file the latched messages are persisted to and reloaded from");
  int estop_window_s = 30;
  app.add_option("--estop-resume-window", estop_window_s,
                 "restarted within this many seconds of the last state write, serve the e-stop as it was; "
                 "later (a power-up), serve it engaged. 0: always engaged")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--curve-secret", curve_secret_file, "broker's CURVE secret key file (from 'keygen'); enables CURVE");
  app.add_option("--allowed-clients", allowed_file, "file of allowed client public keys, one per line (with CURVE)");
  app.add_option("--subscriber-hwm", config.subscriber_hwm, "messages queued per subscriber before dropping")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--publisher-hwm", config.publisher_hwm, "messages queued from publishers")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, off")->capture_default_str();
  app.add_flag("--print-endpoints", print_endpoints,
               "print 'frontend EP' and 'backend EP' (ports resolved) on stdout once bound; for scripts and tests");
  auto* keygen = app.add_subcommand("keygen", "write a new CURVE key pair to PREFIX.pub and PREFIX.key, then exit");
  keygen->add_option("--out", keygen_out, "path prefix of the two files")->required();
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;

  if (*keygen) {
    const auto keys = jetswarm::bus::generate_keypair();
    if (!keys) return fail(keys.error());
    const auto written = jetswarm::bus::write_keypair(keygen_out, keys.value());
    if (!written) return fail(written.error());
    std::cout << "wrote " << written.value()[0] << " (public) and " << written.value()[1] << " (secret)\n";
    return 0;
  }

  if (!config_file.empty()) {
    try {
      const auto node = jetswarm::ConfigNode::parse_file(config_file);
      node.allow_only({"frontend", "backend", "state", "curve_secret", "allowed_clients", "subscriber_hwm",
                       "publisher_hwm", "log_level"});
      const auto given = [&](const char* opt) { return app.count(opt) > 0; };
      if (!given("--frontend")) config.frontend = node.string("frontend", config.frontend);
      if (!given("--backend")) config.backend = node.string("backend", config.backend);
      if (!given("--state")) state_file = node.string("state", state_file);
      if (!given("--curve-secret")) curve_secret_file = node.string("curve_secret", curve_secret_file);
      if (!given("--allowed-clients")) allowed_file = node.string("allowed_clients", allowed_file);
      if (!given("--subscriber-hwm"))
        config.subscriber_hwm = static_cast<int>(node.integer("subscriber_hwm", config.subscriber_hwm));
      if (!given("--publisher-hwm"))
        config.publisher_hwm = static_cast<int>(node.integer("publisher_hwm", config.publisher_hwm));
      if (!given("--log-level")) log_level = node.string("log_level", log_level);
      if (config.subscriber_hwm <= 0 || config.publisher_hwm <= 0) node.fail("subscriber_hwm", "HWMs must be > 0");
      if (!valid_log_level(log_level)) node.fail("log_level", "unknown level '" + log_level + "'");
    } catch (const jetswarm::ConfigError& e) {
      return fail(e.what());
    }
  }
  // Once, after the config file: spdlog refuses (throws) a second logger of the same name.
  if (!jetswarm::setup_logging("swarm-broker", log_level)) return fail("unknown log level '" + log_level + "'");

  if (!state_file.empty()) config.state_file = state_file;
  config.estop_resume_window = std::chrono::seconds(estop_window_s);
  if (curve_secret_file.empty() != allowed_file.empty())
    return fail("CURVE needs both --curve-secret and --allowed-clients");
  if (!curve_secret_file.empty()) {
    const auto secret = jetswarm::bus::read_key_file(curve_secret_file);
    if (!secret) return fail(secret.error());
    if (const auto why = looks_like_public_key(curve_secret_file)) return fail(*why);
    const auto allowed = jetswarm::bus::read_key_list(allowed_file);
    if (!allowed) return fail(allowed.error());
    config.curve = jetswarm::broker::CurveServerConfig{secret.value(), allowed.value()};
  }

  auto broker = jetswarm::broker::Broker::create(config);
  if (!broker) return fail(broker.error());
  // Handlers before the endpoints are printed: whoever reads them may stop the broker at once, and a
  // SIGTERM that arrives before the handler would end it without persisting (exit 143).
  jetswarm::install_stop_signal_handlers();
  if (print_endpoints) {
    std::cout << "frontend " << broker.value()->frontend_endpoint() << "\nbackend "
              << broker.value()->backend_endpoint() << std::endl;
  }
  if (config.curve) spdlog::info("CURVE on; broker public key {}", broker.value()->public_key());
  broker.value()->run(jetswarm::stop_flag());
  return 0;
}

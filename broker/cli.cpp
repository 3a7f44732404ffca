#include "jetswarm/broker/cli.hpp"

#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <optional>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/stop_signal.hpp"

namespace jetswarm::broker {
namespace {

constexpr double kMaxPeerWait_s = 60.0;
// Below this not even a small swarm's poses fit.
constexpr std::int64_t kMinMessageBytes = 4096;
// What one subscriber that never reads may hold in the broker (subscriber_hwm x max_message_bytes): a
// larger product is refused at start rather than found as a robot host out of memory.
constexpr double kMaxSubscriberQueue_bytes = 1024.0 * 1024 * 1024;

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
  return kExitFailed;
}

int run_broker(BrokerArgs args, const std::function<bool(const std::string&)>& given) {
  if (!args.config_file.empty()) {
    try {
      apply_config_file(args, given);
    } catch (const ConfigError& e) {
      return fail(e.what());
    }
  }
  // Once, after the config file: spdlog refuses (throws) a second logger of the same name.
  if (!setup_logging("swarm-broker", args.log_level)) return fail("unknown log level '" + args.log_level + "'");

  BrokerConfig& config = args.config;
  if (!args.state_file.empty()) config.state_file = args.state_file;
  if (!args.peer.empty()) config.peer = args.peer;
  config.peer_wait = std::chrono::milliseconds(static_cast<long>(args.peer_wait_s * 1000.0));
  config.estop_resume_window = std::chrono::seconds(args.estop_resume_window_s);
  if (args.curve_secret_file.empty() != args.allowed_file.empty())
    return fail("CURVE needs both --curve-secret and --allowed-clients");
  if (!args.curve_secret_file.empty()) {
    const auto secret = bus::read_key_file(args.curve_secret_file);
    if (!secret) return fail(secret.error().message);
    if (const auto why = looks_like_public_key(args.curve_secret_file)) return fail(*why);
    const auto allowed = bus::read_key_list(args.allowed_file);
    if (!allowed) return fail(allowed.error().message);
    config.curve = CurveServerConfig{secret.value(), allowed.value()};
  }

  if (const auto why = refuse_queue_bound(config)) return fail(*why);
  spdlog::info("a subscriber that stops reading holds at most {} messages x {} KiB = {:.0f} MiB in the broker",
               config.subscriber_hwm, config.max_message_bytes / 1024, subscriber_queue_bytes(config) / (1024 * 1024));
  auto broker = Broker::create(config);
  if (!broker) return fail(broker.error().message);
  // Handlers before the endpoints are printed: whoever reads them may stop the broker at once, and a
  // SIGTERM that arrives before the handler would end it without persisting (exit 143).
  install_stop_signal_handlers();
  if (args.print_endpoints) {
    std::cout << "frontend " << broker.value()->frontend_endpoint() << "\nbackend "
              << broker.value()->backend_endpoint() << std::endl;
  }
  if (config.curve) spdlog::info("CURVE on; broker public key {}", broker.value()->public_key());
  broker.value()->run(stop_flag());
  return kExitOk;
}

int keygen(const std::string& prefix) {
  const auto keys = bus::generate_keypair();
  if (!keys) return fail(keys.error().message);
  const auto written = bus::write_keypair(prefix, keys.value());
  if (!written) return fail(written.error().message);
  std::cout << "wrote " << written.value()[0] << " (public) and " << written.value()[1] << " (secret)\n";
  return kExitOk;
}

}  // namespace

double subscriber_queue_bytes(const BrokerConfig& config) {
  return static_cast<double>(config.subscriber_hwm) * static_cast<double>(config.max_message_bytes);
}

std::optional<std::string> refuse_queue_bound(const BrokerConfig& config) {
  const double bytes = subscriber_queue_bytes(config);
  if (bytes <= kMaxSubscriberQueue_bytes) return std::nullopt;
  return fmt::format(
      "subscriber_hwm {} x max_message_bytes {} = {:.0f} MiB a subscriber that never reads may hold, over {:.0f} "
      "MiB: lower one of them",
      config.subscriber_hwm, config.max_message_bytes, bytes / (1024 * 1024),
      kMaxSubscriberQueue_bytes / (1024 * 1024));
}

void apply_config_file(BrokerArgs& args, const std::function<bool(const std::string& option)>& given) {
  const auto node = ConfigNode::parse_file(args.config_file);
  node.allow_only({"frontend", "backend", "state", "peer", "curve_secret", "allowed_clients", "subscriber_hwm",
                   "publisher_hwm", "max_message_bytes", "log_level"});
  auto& config = args.config;
  if (!given("--frontend")) config.frontend = node.string("frontend", config.frontend);
  if (!given("--backend")) config.backend = node.string("backend", config.backend);
  if (!given("--state")) args.state_file = node.string("state", args.state_file);
  if (!given("--peer")) args.peer = node.string("peer", args.peer);
  if (!given("--curve-secret")) args.curve_secret_file = node.string("curve_secret", args.curve_secret_file);
  if (!given("--allowed-clients")) args.allowed_file = node.string("allowed_clients", args.allowed_file);
  if (!given("--subscriber-hwm"))
    config.subscriber_hwm = static_cast<int>(node.integer("subscriber_hwm", config.subscriber_hwm));
  if (!given("--publisher-hwm"))
    config.publisher_hwm = static_cast<int>(node.integer("publisher_hwm", config.publisher_hwm));
  if (!given("--max-message-bytes"))
    config.max_message_bytes = node.integer("max_message_bytes", config.max_message_bytes);
  if (!given("--log-level")) args.log_level = node.string("log_level", args.log_level);
  if (config.max_message_bytes < kMinMessageBytes)
    node.fail("max_message_bytes", "must be at least " + std::to_string(kMinMessageBytes));
  if (config.subscriber_hwm <= 0 || config.publisher_hwm <= 0) node.fail("subscriber_hwm", "HWMs must be > 0");
  if (!valid_log_level(args.log_level)) node.fail("log_level", "unknown level '" + args.log_level + "'");
}

void add_broker_options(CLI::App& app, CliContext& ctx) {
  auto& a = ctx.args;
  app.add_option(
         "--config", a.config_file,
         "TOML file with any of: frontend, backend, state, peer, curve_secret, allowed_clients, subscriber_hwm, "
         "publisher_hwm, max_message_bytes, log_level (command-line options override it)")
      ->check(CLI::ExistingFile);
  app.add_option("--frontend", a.config.frontend, "endpoint publishers connect to")->capture_default_str();
  app.add_option("--backend", a.config.backend, "endpoint subscribers connect to")->capture_default_str();
  app.add_option("--state", a.state_file, "file the latched messages are persisted to and reloaded from");
  app.add_option("--peer", a.peer,
                 "the standby peer broker's backend: its latched state is taken before binding (the newer of it and "
                 "the state file's, by seq) and followed while running (docs/DEPLOY.md, standby broker)");
  // At most a minute: nan and 1e300 skipped the wait (the cast to milliseconds), and a start that waits longer
  // than systemd's start timeout (90 s) is killed before it serves anything.
  app.add_option("--peer-wait", a.peer_wait_s, "seconds to wait for the peer's replay before starting without it")
      ->capture_default_str()
      ->check(CLI::PositiveNumber)
      ->check(finite_in(0.0, kMaxPeerWait_s));
  app.add_option("--estop-resume-window", a.estop_resume_window_s,
                 "restarted within this many seconds of the last state write, serve the e-stop as it was; "
                 "later (a power-up), serve it engaged. 0: always engaged")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--curve-secret", a.curve_secret_file,
                 "broker's CURVE secret key file (from 'keygen'); enables CURVE");
  app.add_option("--allowed-clients", a.allowed_file, "file of allowed client public keys, one per line (with CURVE)");
  app.add_option("--subscriber-hwm", a.config.subscriber_hwm, "messages queued per subscriber before dropping")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--publisher-hwm", a.config.publisher_hwm, "messages queued from publishers")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--max-message-bytes", a.config.max_message_bytes,
                 "a larger message closes its publisher's connection; with --subscriber-hwm it bounds what a "
                 "subscriber that never reads holds (docs/DEPLOY.md)")
      ->capture_default_str()
      ->check(CLI::Range(kMinMessageBytes, std::int64_t{1} << 30));
  app.add_option("--log-level", a.log_level, "trace, debug, info, warn, error, off")->capture_default_str();
  app.add_flag("--print-endpoints", a.print_endpoints,
               "print 'frontend EP' and 'backend EP' (ports resolved) on stdout once bound; for scripts and tests");
  ctx.action = [&app, &ctx] {
    return run_broker(ctx.args, [&app](const std::string& option) { return app.count(option) > 0; });
  };
}

void add_keygen_command(CLI::App& app, CliContext& ctx) {
  auto* cmd = app.add_subcommand("keygen", "write a new CURVE key pair to PREFIX.pub and PREFIX.key, then exit");
  auto prefix = std::make_shared<std::string>();
  cmd->add_option("--out", *prefix, "path prefix of the two files")->required();
  cmd->callback([&ctx, prefix] { ctx.action = [prefix] { return keygen(*prefix); }; });
}

}  // namespace jetswarm::broker

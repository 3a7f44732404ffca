// swarm-broker's command line: the broker's options (and a --config file under them) and `keygen`. main.cpp
// registers them and runs the context's action.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <string>

#include "jetswarm/broker/broker.hpp"

namespace jetswarm::broker {

/// swarm-broker's options before the key files are read into a BrokerConfig.
struct BrokerArgs {
  BrokerConfig config;
  std::string config_file;
  std::string state_file;
  std::string peer;  // the standby peer's backend ("": none)
  double peer_wait_s = std::chrono::duration<double>(BrokerConfig{}.peer_wait).count();
  std::string curve_secret_file;
  std::string allowed_file;
  std::string log_level = "info";
  int estop_resume_window_s = 30;
  bool print_endpoints = false;
};

/// Fills each value whose option was not given on the command line (given("--frontend") is false) from the
/// TOML file args.config_file. Throws ConfigError naming the file and key: an unknown key, an HWM <= 0,
/// an unknown log_level.
void apply_config_file(BrokerArgs& args, const std::function<bool(const std::string& option)>& given);

/// What one subscriber that never reads may hold in the broker: subscriber_hwm x max_message_bytes.
double subscriber_queue_bytes(const BrokerConfig& config);
/// Why the broker refuses to start with these bounds (that product over 1 GiB), or nullopt.
std::optional<std::string> refuse_queue_bound(const BrokerConfig& config);

struct CliContext {
  BrokerArgs args;
  /// Runs the broker; keygen's callback replaces it. Returns the exit status.
  std::function<int()> action;
};

/// Every option of the broker itself; sets the action that runs it.
void add_broker_options(CLI::App& app, CliContext& context);
/// `keygen --out PREFIX`: writes a CURVE key pair instead of running the broker.
void add_keygen_command(CLI::App& app, CliContext& context);

}  // namespace jetswarm::broker

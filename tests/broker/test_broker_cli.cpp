// swarm-broker's command line (broker/cli.cpp): a --config file under the command-line options, and the
// option checks that exit 2 before the broker starts.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/broker/cli.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"

using namespace jetswarm;

namespace {

std::string write_config(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("jetswarm_broker_cli_" + name + ".toml");
  std::ofstream(path) << text;
  return path.string();
}

// The ConfigError's message of applying the file with nothing given on the command line ("" if none).
std::string config_error(const std::string& path) {
  broker::BrokerArgs args;
  args.config_file = path;
  try {
    broker::apply_config_file(args, [](const std::string&) { return false; });
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

std::optional<int> parse(std::vector<std::string> args) {
  CLI::App app;
  broker::CliContext context;
  broker::add_broker_options(app, context);
  broker::add_keygen_command(app, context);
  args.insert(args.begin(), "swarm-broker");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return parse_command_line(app, static_cast<int>(argv.size()), argv.data());
}

}  // namespace

TEST_CASE("a --config file fills what the command line did not give, and a given option wins over it") {
  broker::BrokerArgs args;
  args.config_file = write_config("fill", R"(frontend = "tcp://127.0.0.1:7001"
backend = "tcp://127.0.0.1:7002"
state = "/tmp/b.state"
subscriber_hwm = 500
log_level = "warn"
)");
  args.config.frontend = "tcp://127.0.0.1:9001";  // as if given with --frontend
  broker::apply_config_file(args, [](const std::string& option) { return option == "--frontend"; });
  CHECK(args.config.frontend == "tcp://127.0.0.1:9001");
  CHECK(args.config.backend == "tcp://127.0.0.1:7002");
  CHECK(args.state_file == "/tmp/b.state");
  CHECK(args.config.subscriber_hwm == 500);
  CHECK(args.config.publisher_hwm == broker::BrokerConfig{}.publisher_hwm);
  CHECK(args.log_level == "warn");
}

TEST_CASE("a --config file with an HWM of 0, an unknown level or an unknown key is refused, naming the key") {
  CHECK(config_error(write_config("hwm", "publisher_hwm = 0\n")).find("subscriber_hwm") != std::string::npos);
  CHECK(config_error(write_config("level", "log_level = \"loud\"\n")).find("log_level") != std::string::npos);
  CHECK(config_error(write_config("key", "frontnd = \"tcp://*:1\"\n")).find("frontnd") != std::string::npos);
  CHECK(config_error(write_config("good", "publisher_hwm = 1\n")).empty());
}

TEST_CASE(
    "swarm-broker refuses a non-positive HWM, a negative e-stop window, a missing --config or keygen without --out "
    "with exit 2") {
  CHECK(parse({"--subscriber-hwm", "0"}) == kExitBadInput);
  CHECK(parse({"--publisher-hwm", "-1"}) == kExitBadInput);
  CHECK(parse({"--estop-resume-window", "-1"}) == kExitBadInput);
  CHECK(parse({"keygen"}) == kExitBadInput);
  CHECK(parse({"--config", "/nonexistent.toml"}) == kExitBadInput);
  CHECK_FALSE(parse({"--subscriber-hwm", "1", "--estop-resume-window", "0"}).has_value());
}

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

// issue 30 item 8: nan and 1e300 passed PositiveNumber, and the cast to milliseconds made no wait of them.
TEST_CASE("swarm-broker --peer-wait nan or 1e300 skipped the peer wait silently: refused with exit 2") {
  for (const char* bad : {"nan", "inf", "1e300", "61", "0", "-1"})
    CHECK_MESSAGE(parse({"--peer-wait", bad}) == kExitBadInput, bad);
  CHECK_FALSE(parse({"--peer-wait", "60"}).has_value());
  CHECK_FALSE(parse({"--peer-wait", "0.5"}).has_value());
}

// issue 30 item 4c: 10 000 messages x 256 KiB per subscriber was 2.5 GiB a slow subscriber could hold.
TEST_CASE("a subscriber's queue is bounded in bytes: 62.5 MiB by default, over 1 GiB refused at start") {
  broker::BrokerConfig c;
  CHECK(broker::subscriber_queue_bytes(c) == 1000.0 * 64 * 1024);
  CHECK_FALSE(broker::refuse_queue_bound(c));
  c.subscriber_hwm = 10000;  // the old defaults
  c.max_message_bytes = 256 * 1024;
  const auto why = broker::refuse_queue_bound(c);
  REQUIRE(why);
  CHECK(why->find("2500 MiB") != std::string::npos);
  CHECK(parse({"--max-message-bytes", "100"}) == kExitBadInput);
  CHECK(config_error(write_config("small_max", "max_message_bytes = 100\n")).find("max_message_bytes") !=
        std::string::npos);
}

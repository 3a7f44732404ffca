// swarm-sim's command line (sim/cli.cpp): option checks exit 2 before any work, world's camera overrides,
// and the exit statuses of `report`.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <string>
#include <vector>

#include "jetswarm/command_line.hpp"
#include "jetswarm/sim/cli.hpp"

using namespace jetswarm;

namespace {

const std::string kScenario = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/paper_c_leader_obstacle.toml";

// An app with every swarm-sim command, as main.cpp builds it.
struct Sim {
  CLI::App app{"swarm-sim"};
  sim::CliContext context;
  Sim() {
    sim::add_global_options(app, context);
    sim::add_run_command(app, context);
    sim::add_check_command(app, context);
    sim::add_world_command(app, context);
    sim::add_report_command(app, context);
  }
  // The exit status of parsing alone, or nothing when parsing passed.
  std::optional<int> parse(std::vector<std::string> args) {
    args.insert(args.begin(), "swarm-sim");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    return parse_command_line(app, static_cast<int>(argv.size()), argv.data());
  }
  int run() {
    spdlog::drop("swarm-sim");  // run_action registers the logger; each test case makes it anew
    return sim::run_action(context);
  }
};

}  // namespace

TEST_CASE("swarm-sim run refuses a --duration that is not positive with exit 2, and accepts a positive one") {
  CHECK(Sim().parse({"run", kScenario, "--out", "o", "--duration", "0"}) == kExitBadInput);
  CHECK(Sim().parse({"run", kScenario, "--out", "o", "--duration", "-3"}) == kExitBadInput);
  Sim good;
  CHECK_FALSE(good.parse({"run", kScenario, "--out", "o", "--duration", "5"}).has_value());
  CHECK(good.context.action);
}

TEST_CASE("swarm-sim world refuses --drop outside 0..0.99 and a negative --latency or --jitter with exit 2") {
  CHECK(Sim().parse({"world", kScenario, "--drop", "1"}) == kExitBadInput);
  CHECK(Sim().parse({"world", kScenario, "--latency", "-0.1"}) == kExitBadInput);
  CHECK(Sim().parse({"world", kScenario, "--jitter", "-0.1"}) == kExitBadInput);
  CHECK_FALSE(Sim().parse({"world", kScenario, "--drop", "0.99", "--latency", "0", "--jitter", "0.02"}).has_value());
}

TEST_CASE("world's camera overrides replace the values given and keep the scenario's others") {
  sim::Scenario sc;
  sc.camera.latency_s = 0.05;
  sc.camera.drop_probability = 0.1;
  sc.camera.jitter_s = 0.01;
  sim::apply_camera_overrides(sc, {.latency_s = 0.2, .drop_probability = std::nullopt, .jitter_s = 0.0});
  CHECK(sc.camera.latency_s == 0.2);
  CHECK(sc.camera.drop_probability == 0.1);
  CHECK(sc.camera.jitter_s == 0.0);
}

TEST_CASE("swarm-sim exits with 2 without a subcommand") {
  CHECK(Sim().parse({"--log-level", "warn"}) == kExitBadInput);
}

TEST_CASE("swarm-sim with an unknown --log-level exits 2 and runs no command") {
  Sim s;
  const auto out = std::filesystem::temp_directory_path() / "jetswarm_sim_cli_loglevel";
  std::filesystem::remove_all(out);
  REQUIRE_FALSE(s.parse({"--log-level", "loud", "run", kScenario, "--out", out.string()}).has_value());
  CHECK(s.run() == kExitBadInput);
  CHECK_FALSE(std::filesystem::exists(out));
}

TEST_CASE("swarm-sim report: a bad scenario exits 2, a recording that cannot be read exits 1, no report either way") {
  const auto out = std::filesystem::temp_directory_path() / "jetswarm_sim_cli_report";
  std::filesystem::remove_all(out);
  Sim bad_scenario;
  REQUIRE_FALSE(
      bad_scenario.parse({"report", "/nonexistent.mcap", "--scenario", "/nonexistent.toml", "--out", out.string()})
          .has_value());
  CHECK(bad_scenario.run() == kExitBadInput);
  Sim no_recording;
  REQUIRE_FALSE(
      no_recording.parse({"report", "/nonexistent.mcap", "--scenario", kScenario, "--out", out.string()}).has_value());
  CHECK(no_recording.run() == kExitFailed);
  CHECK_FALSE(std::filesystem::exists(out));
}

// jetswarm::process: the one stop-signal handler and the one command-line ending of every binary.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <spdlog/spdlog.h>

#include <csignal>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "jetswarm/command_line.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/stop_signal.hpp"

namespace {
std::optional<int> parse(std::vector<std::string> args) {
  CLI::App app{"test"};
  double number = 0;
  app.add_option("--number", number)->check(CLI::Range(0.0, 1.0));
  app.set_version_flag("--version", "1.0");
  args.insert(args.begin(), "test");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return jetswarm::parse_command_line(app, static_cast<int>(argv.size()), argv.data());
}
}  // namespace

TEST_CASE("SIGTERM and SIGINT set the stop flag, and the process goes on to stop itself") {
  jetswarm::install_stop_signal_handlers();
  for (const int signo : {SIGTERM, SIGINT}) {
    CAPTURE(signo);
    jetswarm::clear_stop_request();
    REQUIRE_FALSE(jetswarm::stop_requested());
    REQUIRE(std::raise(signo) == 0);  // with the default action this test process would end here
    CHECK(jetswarm::stop_requested());
    CHECK(jetswarm::stop_flag().load());
  }
  jetswarm::clear_stop_request();
}

TEST_CASE("installing the handlers twice keeps one handler") {
  jetswarm::install_stop_signal_handlers();
  struct sigaction first {};
  sigaction(SIGTERM, nullptr, &first);
  jetswarm::install_stop_signal_handlers();
  struct sigaction second {};
  sigaction(SIGTERM, nullptr, &second);
  const bool same_handler = first.sa_handler == second.sa_handler;
  const bool ours = second.sa_handler != SIG_DFL && second.sa_handler != SIG_IGN;
  CHECK(same_handler);
  CHECK(ours);
  CHECK((second.sa_flags & SA_RESTART) == 0);  // an interrupted wait returns, so its loop sees the flag
}

TEST_CASE("a command line ends with 0 for --help and --version, 2 for any bad input, never CLI11's codes") {
  CHECK(parse({}) == std::nullopt);
  CHECK(parse({"--number", "0.5"}) == std::nullopt);
  CHECK(parse({"--help"}) == jetswarm::kExitOk);
  CHECK(parse({"--version"}) == jetswarm::kExitOk);
  CHECK(parse({"--no-such-option"}) == jetswarm::kExitBadInput);
  CHECK(parse({"--number"}) == jetswarm::kExitBadInput);
  CHECK(parse({"--number", "two"}) == jetswarm::kExitBadInput);
  CHECK(parse({"--number", "7"}) == jetswarm::kExitBadInput);
  CHECK(parse({"stray"}) == jetswarm::kExitBadInput);
}

TEST_CASE("run_command_line adds the parts in order, parses, and runs the action only when parsing went on") {
  struct Context {
    std::vector<std::string> added;
    int number = 0;
    int runs = 0;
  };
  const auto run = [](std::vector<const char*> argv) {
    argv.insert(argv.begin(), "test");
    CLI::App app{"test"};
    Context context;
    const int status = jetswarm::run_command_line(static_cast<int>(argv.size()), argv.data(), app, context,
                                                  {[](CLI::App& a, Context& c) {
                                                     c.added.push_back("options");
                                                     a.add_option("--number", c.number);
                                                   },
                                                   [](CLI::App& a, Context& c) {
                                                     c.added.push_back("command");
                                                     a.add_subcommand("go")->callback([&c] { c.number += 100; });
                                                   }},
                                                  [](Context& c) {
                                                    ++c.runs;
                                                    return c.number;
                                                  });
    return std::pair{status, context};
  };
  const auto [status, context] = run({"--number", "7", "go"});
  CHECK(status == 107);  // the action's own status, after the subcommand's callback
  CHECK(context.runs == 1);
  CHECK(context.added == std::vector<std::string>{"options", "command"});
  const auto [help_status, help_context] = run({"--help"});
  CHECK(help_status == jetswarm::kExitOk);
  CHECK(help_context.runs == 0);
  const auto [bad_status, bad_context] = run({"--number", "x"});
  CHECK(bad_status == jetswarm::kExitBadInput);
  CHECK(bad_context.runs == 0);
}

TEST_CASE("run_command_line without an action runs the context's action") {
  struct Context {
    std::function<int()> action;
  };
  const char* argv[] = {"test", "go"};
  CLI::App app{"test"};
  Context context;
  const int status = jetswarm::run_command_line(
      2, argv, app, context,
      {[](CLI::App& a, Context& c) { a.add_subcommand("go")->callback([&c] { c.action = [] { return 42; }; }); }});
  CHECK(status == 42);
}

TEST_CASE("run_command_line gives every program --version: its file name and the project's version") {
  struct Context {};
  const char* argv[] = {"/usr/bin/swarm-test", "--version"};
  CLI::App app{"test"};
  Context context;
  const int status =
      jetswarm::run_command_line(2, argv, app, context, {[](CLI::App&, Context&) {}}, [](Context&) { return 9; });
  CHECK(status == jetswarm::kExitOk);  // the version is printed and the action never runs
  REQUIRE(app.get_version_ptr() != nullptr);
  CHECK(jetswarm::version_line(argv[0]) == std::string("swarm-test ") + jetswarm::kVersion);
  CHECK(std::string(jetswarm::kVersion).find('.') != std::string::npos);  // project()'s x.y.z
}

namespace {
int run_command(const std::function<int()>& command, const std::string& log_level = "warn") {
  spdlog::drop("test");  // run_command registers the logger; each call makes it anew
  return jetswarm::run_command("test", log_level, command);
}
}  // namespace

TEST_CASE("run_command returns the command's status with the stop-signal handlers installed") {
  std::signal(SIGTERM, SIG_DFL);
  CHECK(run_command([] { return std::raise(SIGTERM) == 0 ? 7 : -1; }) == 7);  // the default would end the test
  jetswarm::clear_stop_request();
}

TEST_CASE("run_command: a bad log level or no command is bad input, and nothing runs") {
  bool ran = false;
  const auto command = [&ran] {
    ran = true;
    return 0;
  };
  CHECK(run_command(command, "loud") == jetswarm::kExitBadInput);
  CHECK_FALSE(ran);
  CHECK(run_command({}) == jetswarm::kExitBadInput);
}

TEST_CASE("run_command: a ConfigError or std::invalid_argument is bad input, any other exception a failure") {
  CHECK(run_command([]() -> int { throw jetswarm::ConfigError("robot.toml: [board] type: unknown"); }) ==
        jetswarm::kExitBadInput);
  CHECK(run_command([]() -> int { throw std::invalid_argument("--bus 300: must be 0..255"); }) ==
        jetswarm::kExitBadInput);
  CHECK(run_command([]() -> int { throw std::runtime_error("I2C write failed"); }) == jetswarm::kExitFailed);
}

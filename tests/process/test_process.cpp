// jetswarm::process: the one stop-signal handler and the one command-line ending of every binary.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <csignal>
#include <string>
#include <vector>

#include "jetswarm/command_line.hpp"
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

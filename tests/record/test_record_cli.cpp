// swarm-record's command line (broker/record/cli.cpp): the options as RecordOptions, and the checks that
// exit 2 before anything is recorded.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <optional>
#include <string>
#include <vector>

#include "jetswarm/command_line.hpp"
#include "jetswarm/record/cli.hpp"

using namespace jetswarm;

namespace {

struct Record {
  CLI::App app;
  record::CliContext context;
  Record() { record::add_record_options(app, context); }
  std::optional<int> parse(std::vector<std::string> args) {
    args.insert(args.begin(), "swarm-record");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    return parse_command_line(app, static_cast<int>(argv.size()), argv.data());
  }
};

}  // namespace

TEST_CASE(
    "swarm-record's options become RecordOptions: KiB to bytes, no duration unless given, the program as library") {
  Record r;
  REQUIRE_FALSE(r.parse({"--out", "run.mcap", "--chunk-kib", "64", "--sync", "--topics", "poses", "state/"}));
  const auto o = record::record_options(r.context.args);
  CHECK(o.backend == "tcp://127.0.0.1:5556");
  CHECK(o.out == "run.mcap");
  CHECK(o.topics == std::vector<std::string>{"poses", "state/"});
  CHECK(o.writer.chunk_size_bytes == 64 * 1024);
  CHECK(o.writer.sync_each_chunk);
  CHECK_FALSE(o.duration_s);
  CHECK(o.writer.library.starts_with("jetswarm swarm-record "));

  Record timed;
  REQUIRE_FALSE(timed.parse({"--out", "run.mcap", "--duration", "2.5"}));
  CHECK(record::record_options(timed.context.args).duration_s == 2.5);
  CHECK(record::record_options(timed.context.args).writer.chunk_size_bytes == mcap::WriterOptions{}.chunk_size_bytes);
}

TEST_CASE("swarm-record writes the Foxglove channels unless --no-foxglove") {
  Record r;
  REQUIRE_FALSE(r.parse({"--out", "run.mcap"}));
  CHECK(record::record_options(r.context.args).foxglove);
  Record off;
  REQUIRE_FALSE(off.parse({"--out", "run.mcap", "--no-foxglove"}));
  CHECK_FALSE(record::record_options(off.context.args).foxglove);
}

TEST_CASE(
    "swarm-record refuses a missing --out, a non-positive --duration and a --chunk-kib outside 1..1048576 with exit "
    "2") {
  CHECK(Record().parse({}) == kExitBadInput);
  CHECK(Record().parse({"--out", "r.mcap", "--duration", "0"}) == kExitBadInput);
  CHECK(Record().parse({"--out", "r.mcap", "--chunk-kib", "0"}) == kExitBadInput);
  CHECK(Record().parse({"--out", "r.mcap", "--chunk-kib", "1048577"}) == kExitBadInput);
  CHECK(Record().parse({"--out", "r.mcap", "--progress", "-1"}) == kExitBadInput);
}

// issue 30 item 8: nan passed PositiveNumber and then meant "no duration".
TEST_CASE(
    "swarm-record --duration nan ran until killed: a non-finite, negative or absurd duration is refused, exit 2") {
  for (const char* bad : {"nan", "inf", "-inf", "-1", "1e300"})
    CHECK_MESSAGE(Record().parse({"--out", "r.mcap", "--duration", bad}) == kExitBadInput, bad);
  Record week;
  REQUIRE_FALSE(week.parse({"--out", "r.mcap", "--duration", "604800"}));
  CHECK(record::record_options(week.context.args).duration_s == 604800.0);
}

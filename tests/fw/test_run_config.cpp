// A robot's config file from jetswarm::model's one table of keys: the loader and the writer agree.
#include <doctest/doctest.h>

#include <cmath>
#include <sstream>
#include <string>

#include "jetswarm/config.hpp"
#include "jetswarm/fw/run_config.hpp"
#include "jetswarm/model/control_config.hpp"

using namespace jetswarm;
using namespace jetswarm::fw;
using model::flag_keys;
using model::number_keys;

namespace {
// A config with every table key away from its default (and within its bounds), every flag flipped.
RunConfig everything_changed() {
  RunConfig c;
  c.app.id = 42;
  c.app.clock = ClockSync::Mode::estimate;
  c.frontend = "tcp://10.0.0.2:5555";
  c.backend = "tcp://10.0.0.2:5556";
  c.board.kind = BoardKind::sim;
  for (const auto& k : number_keys()) k.field(c.app.control) += 0.125;
  for (const auto& k : flag_keys()) k.field(c.app.control) = !k.field(c.app.control);
  auto& s = c.app.control.robot.safety;
  s.safety_distance_m = 2.0 * s.body_radius_m + 0.05;  // a valid pair: at least two bodies
  s.arena = control::Arena{{-0.5, -0.25}, {4.5, 3.0}};
  return c;
}
}  // namespace

TEST_CASE("every key of the table reads back what the writer wrote, and none is left at its default") {
  const RunConfig written = everything_changed();
  const std::string text = write_run_config_toml(written, "round trip");
  CAPTURE(text);
  RunConfig read = parse_run_config(text, "written.toml");
  RunConfig expected = written;
  RunConfig defaults;
  for (const auto& k : number_keys()) {
    CAPTURE(k.key);
    CHECK(k.field(read.app.control) == k.field(expected.app.control));
    CHECK(k.field(read.app.control) != k.field(defaults.app.control));
  }
  for (const auto& k : flag_keys()) {
    CAPTURE(k.key);
    CHECK(k.field(read.app.control) == k.field(expected.app.control));
  }
  CHECK(read.app.id == 42);
  CHECK(read.app.clock == ClockSync::Mode::estimate);
  CHECK(read.frontend == written.frontend);
  CHECK(read.backend == written.backend);
  CHECK(read.board.kind == BoardKind::sim);
  REQUIRE(read.app.control.robot.safety.arena.has_value());
  CHECK(read.app.control.robot.safety.arena->max_m.x() == 4.5);
  CHECK(read.app.control.robot.safety.arena->min_m.y() == -0.25);
}

TEST_CASE("each table key is refused out of its bounds and as NaN, naming the table and key") {
  for (const auto& k : number_keys()) {
    CAPTURE(k.key);
    const double bad = std::isfinite(k.max) ? k.max * 2.0 + 1.0 : k.min - 1.0;
    std::ostringstream text;
    text << "[robot]\nid = 1\n[" << k.robot_table << "]\n" << k.key << " = " << bad << "\n";
    const std::string where = std::string(k.robot_table) + "." + std::string(k.key);
    CHECK_THROWS_WITH_AS(parse_run_config(text.str(), "bad.toml"), doctest::Contains(where.c_str()), ConfigError);
    std::ostringstream nan;
    nan << "[robot]\nid = 1\n[" << k.robot_table << "]\n" << k.key << " = nan\n";
    CHECK_THROWS_AS(parse_run_config(nan.str(), "nan.toml"), ConfigError);
  }
  CHECK_THROWS_WITH_AS(parse_run_config("[robot]\nid = 1\n[leader]\nk_muu = 1.0\n", "typo.toml"),
                       doctest::Contains("leader.k_muu: unknown key"), ConfigError);
  CHECK_THROWS_WITH_AS(
      parse_run_config("[robot]\nid = 1\n[control]\nll_switch_below = 0.5\nll_resume_above = 0.4\n", "ll.toml"),
      doctest::Contains("hysteresis"), ConfigError);
}

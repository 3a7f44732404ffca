// jetswarm::model's table of keys: its live parameters, a robot (RobotApp on a simulated clock)
// refusing over the bus what the table does not allow, and docs/CONFIG.md made from it.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/control/formation.hpp"
#include "jetswarm/fw/robot_app.hpp"
#include "jetswarm/model/control_config.hpp"

using namespace jetswarm;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A robot that has heard one pose, like one on the floor.
fw::RobotApp robot() {
  fw::RobotApp app(fw::RobotAppConfig{});
  bus::Poses p;
  p.capture_time_s = 0.0;
  bus::RobotPose r;
  r.id = 1;
  r.quality = 1.0;
  p.robots = {r};
  app.on_message(p, 0.0);
  // A member of the default group (params are for a group's robots: one in no group takes none).
  bus::FormationCmd alone;
  alone.leader_id = 1;
  alone.preset = "column";
  alone.spacing_m = 0.3;
  app.on_message(alone, 0.0);
  return app;
}

// The message as a robot receives it: encoded and decoded by the bus's codec.
bus::Message over_the_bus(const bus::Message& m) {
  const bus::Buffer bytes = bus::encode(m);
  auto decoded = bus::decode_message(bus::topic_of(m), bytes);
  REQUIRE(decoded);
  return decoded.value();
}

}  // namespace

TEST_CASE("every live parameter has a unit, a default inside its bounds, and finite bounds") {
  REQUIRE(!model::live_keys().empty());
  for (const auto* p : model::live_keys()) {
    CAPTURE(p->key);
    CHECK(!p->unit.empty());
    CHECK(std::isfinite(p->min));
    CHECK(std::isfinite(p->max));
    CHECK(p->max > p->min);
    CHECK_FALSE(model::refuse_live_param(p->key, model::default_of(*p)));
    CHECK(model::find_key(p->key) == p);
  }
}

TEST_CASE("every live parameter is a formation gain: the robot applies them with set_gains") {
  model::ControlConfig c;
  const auto* first = reinterpret_cast<const char*>(&c.gains);
  for (const auto* p : model::live_keys()) {
    CAPTURE(p->key);
    const auto* field = reinterpret_cast<const char*>(&p->field(c));
    CHECK(field >= first);
    CHECK(field + sizeof(double) <= first + sizeof(c.gains));
  }
}

TEST_CASE("a gain of 1e308, NaN, infinity, zero or an unknown key is refused by the table with the bound named") {
  const auto huge = model::refuse_live_param("k_l_per_s", 1e308);
  REQUIRE(huge);
  CHECK(huge->find("k_l_per_s = 1e+308 not in (0, 10]") != std::string::npos);
  CHECK(model::refuse_live_param("k_l_per_s", kNaN));
  CHECK(model::refuse_live_param("k_psi_per_s", kInf));
  CHECK(model::refuse_live_param("k_l_per_s", 0.0));          // open at 0: a zero P gain stops the law
  CHECK_FALSE(model::refuse_live_param("ki_l_per_s2", 0.0));  // 0 = the paper's law
  CHECK(model::refuse_live_param("ki_l_per_s2", -0.1));
  CHECK(model::refuse_live_param("max_speed", 1.0)->find("unknown parameter 'max_speed'") != std::string::npos);
}

TEST_CASE("robots take any positive gain from the bus: a 1e308 gain is refused, logged, not applied, not echoed") {
  auto app = robot();
  app.on_message(over_the_bus(bus::ParamsCmd{7, {{"k_l_per_s", 1e308}}}), 0.01);
  auto s = app.step(0.02);
  CHECK(s.state.echoed.params != 7);
  CHECK(s.state.last_error.find("cmd/params 7 refused") != std::string::npos);
  CHECK(s.state.last_error.find("k_l_per_s = 1e+308 not in (0, 10]") != std::string::npos);

  // Not from the bus's codec (it refuses NaN), but the robot's own check holds too.
  app.on_message(bus::ParamsCmd{8, {{"k_psi_per_s", kNaN}}}, 0.03);
  s = app.step(0.04);
  CHECK(s.state.echoed.params != 8);
  CHECK(s.state.last_error.find("cmd/params 8 refused") != std::string::npos);

  // All or nothing: a good gain beside a bad one is not applied either.
  app.on_message(over_the_bus(bus::ParamsCmd{9, {{"k_psi_per_s", 2.0}, {"ki_l_per_s2", 1e300}}}), 0.05);
  s = app.step(0.06);
  CHECK(s.state.echoed.params != 9);
  CHECK(s.state.last_error.find("ki_l_per_s2") != std::string::npos);

  // Inside the table's bounds it is applied and echoed.
  app.on_message(over_the_bus(bus::ParamsCmd{10, {{"k_l_per_s", 2.5}, {"ki_l_per_s2", 0.0}}}), 0.07);
  s = app.step(0.08);
  CHECK(s.state.echoed.params == 10);
}

TEST_CASE("docs/CONFIG.md is what `swarm-fw config-reference` prints (regenerate it when a key changes)") {
  const std::string path = std::string(JETSWARM_SOURCE_DIR) + "/docs/CONFIG.md";
  std::ifstream in(path);
  REQUIRE_MESSAGE(in.good(), path << " is missing: swarm-fw config-reference > docs/CONFIG.md");
  std::stringstream file;
  file << in.rdbuf();
  const std::string generated = model::config_reference_markdown();
  CHECK_MESSAGE(file.str() == generated,
                "docs/CONFIG.md is out of date: run `build/firmware/app/swarm-fw config-reference > docs/CONFIG.md`");
  for (const auto& k : model::number_keys()) CHECK(generated.find("`" + std::string(k.key) + "`") != std::string::npos);
  for (const auto& k : model::flag_keys()) CHECK(generated.find("`" + std::string(k.key) + "`") != std::string::npos);
}

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <string>

#include "jetswarm/config.hpp"

using jetswarm::ConfigError;
using jetswarm::ConfigNode;

namespace {
std::string error_of(const std::string& text, const auto& fn) {
  try {
    fn(ConfigNode::parse_text(text, "x.toml"));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("a missing key names the file and the key path") {
  const auto e = error_of("[a]\nb = 1\n", [](const ConfigNode& n) { (void)n.table("a").number("c"); });
  CHECK(e == "x.toml:1:1: a.c: missing (required)");
}

TEST_CASE("a wrong type names the line, the key and both types") {
  const auto e = error_of("[a]\nb = \"x\"\n", [](const ConfigNode& n) { (void)n.table("a").number("b"); });
  CHECK(e == "x.toml:2:5: a.b: must be a number, got a string");
}

TEST_CASE("NaN and negative values are rejected where a positive number is needed") {
  CHECK(error_of("r = nan\n", [](const ConfigNode& n) { (void)n.positive("r"); }).find("finite") != std::string::npos);
  CHECK(error_of("r = -0.1\n", [](const ConfigNode& n) { (void)n.positive("r"); }).find("must be > 0") !=
        std::string::npos);
}

TEST_CASE("array-of-tables elements carry their index in the path") {
  const auto e = error_of("[[robots]]\nid = 1\n[[robots]]\nid = 1.5\n", [](const ConfigNode& n) {
    for (const auto& r : n.tables("robots")) (void)r.integer("id");
  });
  CHECK(e == "x.toml:4:6: robots[1].id: must be an integer, got a number");
}

TEST_CASE("unknown keys are errors so a typo never falls back to a default") {
  const auto e = error_of("spede = 1\n", [](const ConfigNode& n) { n.allow_only({"speed"}); });
  CHECK(e.find("spede: unknown key (expected one of: speed)") != std::string::npos);
}

TEST_CASE("a syntax error gives line and column") {
  const auto e = error_of("a = [1, 2\n", [](const ConfigNode&) {});
  CHECK(e.rfind("x.toml:", 0) == 0);
}

TEST_CASE("integers are accepted as numbers, fixed-size arrays are checked") {
  const ConfigNode n = ConfigNode::parse_text("p = [1, 2.5]\n", "x.toml");
  const auto v = n.numbers("p", 2);
  CHECK(v[0] == 1.0);
  CHECK(v[1] == 2.5);
  CHECK(error_of("p = [1]\n", [](const ConfigNode& c) { (void)c.numbers("p", 2); }).find("must have 2") !=
        std::string::npos);
}

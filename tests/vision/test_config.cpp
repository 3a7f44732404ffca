// The vision config: what it accepts, and the errors a newcomer meets.
#include <doctest/doctest.h>

#include "scene.hpp"

using namespace jetswarm::vision;

namespace {

std::string error_of(const std::string& text) {
  const auto r = parse_vision_config(text, "vision.toml");
  REQUIRE_FALSE(r);
  return r.error().message;
}

}  // namespace

TEST_CASE("the tests' config resolves every colour it uses") {
  const auto cfg = test::config();
  CHECK(cfg.robots.size() == 3);
  CHECK(cfg.color("red").hsv.wraps());
  CHECK(cfg.color("green").name == "green");
}

TEST_CASE("an unknown key is an error naming file, line and key") {
  const auto e = error_of("[tags]\ndiamter_m = 0.05\n");
  MESSAGE(e);
  CHECK(e.find("vision.toml:2") != std::string::npos);
  CHECK(e.find("diamter_m") != std::string::npos);
}

TEST_CASE("inconsistent robots are refused") {
  CHECK(error_of("[[robots]]\nid = 1\nfront = \"red\"\nback = \"red\"\n").find("same colour") != std::string::npos);
  CHECK(error_of("[[robots]]\nid = 1\nfront = \"red\"\nback = \"blue\"\n[[robots]]\nid = 2\nfront = \"red\"\nback = "
                 "\"blue\"\n")
            .find("could not be told apart") != std::string::npos);
  CHECK(error_of("[[robots]]\nid = 1\nfront = \"red\"\nback = \"blue\"\n[[robots]]\nid = 1\nfront = \"red\"\nback = "
                 "\"green\"\n")
            .find("listed twice") != std::string::npos);
  CHECK(error_of("[[robots]]\nid = 1\nfront = \"mauve\"\nback = \"blue\"\n").find("unknown colour 'mauve'") !=
        std::string::npos);
  CHECK(error_of("[[robots]]\nid = 1\nfront = \"green\"\nback = \"blue\"\n[obstacles]\ncolor = \"green\"\n")
            .find("obstacle colour") != std::string::npos);
}

TEST_CASE("a [[colors]] table overrides a built-in colour and can add a new one") {
  const auto r = parse_vision_config(
      "[[colors]]\nname = \"red\"\nhue = [175, 4]\n[[colors]]\nname = \"pink\"\nhue = [160, 170]\nsaturation = [40, "
      "255]\n[[robots]]\nid = 1\nfront = \"pink\"\nback = \"red\"\n",
      "vision.toml");
  REQUIRE_MESSAGE(r, (r ? "" : r.error().message));
  CHECK(r->color("red").hsv.hue_min == 175);
  CHECK(r->color("red").hsv.sat_min == 90);  // the built-in's other bounds are kept
  CHECK(r->color("pink").hsv.sat_min == 40);
  CHECK(error_of("[[colors]]\nname = \"pink\"\n").find("hue") != std::string::npos);
  CHECK(error_of("[[colors]]\nname = \"red\"\nhue = [175, 200]\n").find("not in [0, 179]") != std::string::npos);
}

TEST_CASE("colors_to_toml writes what parse reads back") {
  const auto cfg = test::config();
  const auto again = parse_vision_config(std::string(test::kConfigText) + colors_to_toml(cfg), "vision.toml");
  REQUIRE_MESSAGE(again, (again ? "" : again.error().message));
  CHECK(again->color("red").hsv.hue_min == cfg.color("red").hsv.hue_min);
  CHECK(again->color("cyan").bgr == cfg.color("cyan").bgr);
}

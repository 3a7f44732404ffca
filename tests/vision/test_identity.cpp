// Every robot's identity beyond doubt (issue 32, items 1 and 2): a blob serves at most one robot in a
// frame, tracking and acquisition together, and no two robots wear the same colour pair in either order.
#include <doctest/doctest.h>

#include <cmath>

#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"
#include "jetswarm/vision/tag_set.hpp"
#include "scene.hpp"

using namespace jetswarm;
using namespace jetswarm::vision;

namespace {

// Robot 4 wears red from robot 1 and yellow from robot 2: with those two nose to nose, robot 1's red
// front tag and robot 2's yellow front tag are one tag spacing (7 cm) apart, a red/yellow pair. Top
// plates of 6.5 cm radius keep the bodies 1 cm apart there.
constexpr const char* kSharedColours = R"(
[tags]
diameter_m = 0.05
spacing_m = 0.07
height_m = 0.10

[body]
radius_m = 0.065

[[robots]]
id = 1
front = "red"
back = "blue"

[[robots]]
id = 2
front = "yellow"
back = "magenta"

[[robots]]
id = 4
front = "red"
back = "yellow"
)";

VisionConfig config_of(const std::string& text) {
  auto r = parse_vision_config(text, "test.toml");
  if (!r) throw std::runtime_error(r.error().message);
  return r.value();
}

const bus::RobotPose& pose_of(const FrameResult& r, std::uint16_t id) {
  for (const auto& p : r.poses)
    if (p.id == id) return p;
  throw std::runtime_error("no pose for robot " + std::to_string(id));
}

// Frame i (30 fps): robot 1 drives along x at 0.1 m/s; robot 2 comes towards it backwards and from
// frame 30 on drives nose to nose with it (front tags 7 cm apart), the pair turning slowly.
std::vector<RenderedRobot> convoy(int i) {
  const double t = i / 30.0;
  const double heading = 0.15 * t;
  const Vec2 along = unit(heading);
  const Vec2 p1 = Vec2(0.6, 0.7) + 0.1 * t * along;
  const double gap = 0.14 + 0.3 * std::max(0.0, 1.0 - t);  // axle to axle: 0.44 m at first, then 0.14 m
  const Vec2 p2 = p1 + gap * along;
  return {{1, p1.x(), p1.y(), heading}, {2, p2.x(), p2.y(), wrap_angle(heading + kPi)}};
}

}  // namespace

TEST_CASE("a robot out of view gets no pose from other robots' tags, and is acquired at once when it enters") {
  const VisionConfig cfg = config_of(kSharedColours);
  const CameraModel camera = test::camera_720p();
  const FloorFrame floor = test::floor_frame();
  const Renderer renderer(camera, floor);
  RenderOptions o = RenderOptions::from_config(cfg);
  o.blur_sigma_px = 0.8;
  o.noise_sigma = 2.0;
  o.supersampling = 2;
  Pipeline pipeline(camera, floor, cfg);
  const double dt = 1.0 / 30.0;
  int phantom_frames = 0;
  for (int i = 0; i < 300; ++i) {
    const auto robots = convoy(i);
    o.seed = static_cast<std::uint64_t>(i + 1);
    const auto r = pipeline.process(renderer.render(robots, {}, o), i * dt);
    CAPTURE(i);
    for (const auto& truth : robots) {
      const auto& p = pose_of(r, truth.id);
      REQUIRE_FALSE(p.lost);
      CHECK(std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m) < 0.005);
    }
    const auto& p4 = pose_of(r, 4);
    phantom_frames += p4.lost ? 0 : 1;
    CHECK(p4.lost);
    CHECK(p4.quality == 0.0);
  }
  CHECK(phantom_frames == 0);
  // Robot 4 enters (put down in view at frame 300): found on the next whole-frame search, never gated as a jump.
  const auto period = static_cast<int>(cfg.tracking.reacquire_period_frames);
  const RenderedRobot four{4, 1.6, 1.3, 2.0};
  int found_at = -1;
  for (int i = 300; i < 300 + period + 10; ++i) {
    auto robots = convoy(i);
    robots.push_back(four);
    o.seed = static_cast<std::uint64_t>(i + 1);
    const auto r = pipeline.process(renderer.render(robots, {}, o), i * dt);
    const auto& p4 = pose_of(r, 4);
    if (found_at < 0 && !p4.lost) found_at = i;
    if (found_at >= 0) {
      CAPTURE(i);
      REQUIRE_FALSE(p4.lost);
      CHECK(std::hypot(p4.x_m - four.x_m, p4.y_m - four.y_m) < 0.005);
      CHECK(std::abs(wrap_angle(p4.heading_rad - four.heading_rad)) < 0.02);
      if (i > found_at) CHECK_FALSE(r.full_frame_search);  // every robot tracked: no more searches
    }
  }
  MESSAGE("robot 4 found " << found_at - 300 << " frames after it entered (whole-frame search every " << period
                           << " frames while a robot is missing)");
  REQUIRE(found_at >= 0);
  CHECK(found_at - 300 < period);
  CHECK(pipeline.stats().rejected_jumps == 0);
}

TEST_CASE("a reversed pair is refused at load, naming both robots") {
  const auto r = parse_vision_config(
      "[[robots]]\nid = 1\nfront = \"red\"\nback = \"blue\"\n[[robots]]\nid = 4\nfront = \"blue\"\nback = \"red\"\n",
      "vision.toml");
  REQUIRE_FALSE(r);
  MESSAGE(r.error().message);
  CHECK(r.error().message.find("vision.toml:") != std::string::npos);
  CHECK(r.error().message.find("robot 1 wears red/blue, the reverse of blue/red") != std::string::npos);
  CHECK(parse_vision_config(kSharedColours, "vision.toml"));  // sharing one colour is fine
}

TEST_CASE("the tag set tells apart one robot per unordered colour pair, or one per ArUco marker") {
  // Built in: red, orange, yellow, green, cyan, blue, magenta; green kept for obstacles leaves 6: 15 pairs.
  const auto six = tag_set_capacity(test::config());
  CHECK(six.colors.size() == builtin_color_names().size() - 1);
  CHECK(six.robots == six.colors.size() * (six.colors.size() - 1) / 2);
  const auto all = tag_set_capacity(config_of(kSharedColours));  // no obstacle colour
  CHECK(all.colors.size() == builtin_color_names().size());
  CHECK(all.robots == all.colors.size() * (all.colors.size() - 1) / 2);
  const auto pink = tag_set_capacity(config_of(
      "[[colors]]\nname = \"pink\"\nhue = [160, 170]\n[[robots]]\nid = 1\nfront = \"pink\"\nback = \"red\"\n"));
  CHECK(pink.robots == all.robots + all.colors.size());  // one more colour pairs with every other
  const auto aruco = tag_set_capacity(config_of("[tags]\nkind = \"aruco\"\naruco_dictionary = \"DICT_4X4_100\"\n"));
  CHECK(aruco.robots == 100);
  const std::string line = describe_tag_set(test::config());
  MESSAGE(line);
  CHECK(line.find("up to " + std::to_string(six.robots) + " robots told apart") != std::string::npos);
  CHECK(line.find("3 configured") != std::string::npos);
}

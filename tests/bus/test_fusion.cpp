// The several-camera merge rule (bus/fusion.hpp): one pose per robot, one entry per obstacle.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <vector>

#include "jetswarm/bus/clock_sync.hpp"
#include "jetswarm/bus/fusion.hpp"
#include "jetswarm/bus/messages.hpp"

using namespace jetswarm::bus;

namespace {

RobotPose seen(std::uint16_t id, double x, double y, double heading, double quality, bool lost = false) {
  return {id, x, y, heading, quality, lost};
}

// A border fade as swarm-vision applies it: 1 inside, falling linearly to 0 over `fade_m` at the edge.
double fade(double distance_to_edge_m, double fade_m) { return std::clamp(distance_to_edge_m / fade_m, 0.0, 1.0); }

}  // namespace

TEST_CASE("fusion: one camera only gives its pose and stamp unchanged") {
  PoseFusion f;
  for (int k = 0; k < 5; ++k) {
    const auto p = f.take(3, seen(7, 0.1 * k, 2.0, 0.5, 0.2 + 0.1 * k), 10.0 + k / 30.0);
    REQUIRE(p);
    CHECK(p->pose.x_m == 0.1 * k);
    CHECK(p->pose.y_m == 2.0);
    CHECK(p->pose.heading_rad == 0.5);
    CHECK(p->capture_time_s == 10.0 + k / 30.0);
    CHECK(p->cameras == 1);
  }
}

TEST_CASE("fusion: two cameras' poses of one robot give one, continuous across the strip") {
  // Robot 1 drives along +x at 0.2 m/s through the strip x in [0.9, 1.1] that cameras 0 (x < 1.1) and 1
  // (x > 0.9) share. Their calibrations disagree by 4 mm (camera 0 reads 2 mm long, camera 1 2 mm short) and
  // their frames are 13 ms apart (not synchronised). Each sighting's quality is the border fade.
  const double v = 0.2, strip0 = 0.9, strip1 = 1.1, bias = 0.002;
  FrameFusion fusion;
  std::vector<FusedPose> out;
  for (int k = 0; k < 150; ++k) {  // 30 Hz each, 5 s: x from 0.5 to 1.5
    for (int cam = 0; cam < 2; ++cam) {
      const double t = k / 30.0 + (cam == 1 ? 0.013 : 0.0);
      const double x = 0.5 + v * t;
      Poses frame;
      frame.camera_id = static_cast<std::uint16_t>(cam);
      frame.capture_time_s = 100.0 + t;
      const bool visible = cam == 0 ? x < strip1 : x > strip0;
      const double q = cam == 0 ? fade(strip1 - x, strip1 - strip0) : fade(x - strip0, strip1 - strip0);
      frame.robots.push_back(seen(1, x + (cam == 0 ? bias : -bias), 2.0, 0.0, visible ? q : 0.0, !visible));
      const auto fused = fusion.take(frame);
      REQUIRE(fused.size() <= 1);  // never two poses for one robot (none: the other camera's frames carry it)
      if (!fused.empty() && !fused[0].pose.lost) out.push_back(fused[0]);
    }
  }
  REQUIRE(out.size() >= 170);  // each camera sees 3 s of the 5: 180 frames with the robot
  double worst = 0.0;
  for (std::size_t i = 1; i < out.size(); ++i) {
    // Where the robot was at the stamp the fused pose carries: the step between two fused poses beyond the
    // motion between their stamps. A switch between the cameras would step by 2 * bias = 4 mm.
    const double moved = v * (out[i].capture_time_s - out[i - 1].capture_time_s);
    worst = std::max(worst, std::abs(out[i].pose.x_m - out[i - 1].pose.x_m - moved));
  }
  CHECK(worst < 0.5e-3);  // the calibrations' 4 mm spread over the strip's ~60 sightings: < 0.1 mm a step
  // Outside the strip each camera's pose alone.
  CHECK(out.front().pose.x_m == doctest::Approx(0.5 + bias));
  CHECK(out.back().cameras == 1);
  CHECK(out.back().pose.x_m - (0.5 + v * (out.back().capture_time_s - 100.0)) == doctest::Approx(-bias));
}

TEST_CASE("fusion: the fused stamp is the weighted mean of the sightings' stamps") {
  PoseFusion f;
  REQUIRE(f.take(0, seen(2, 1.0, 0.0, 0.0, 1.0), 5.0));
  const auto p = f.take(1, seen(2, 1.02, 0.0, 0.0, 1.0), 5.02);
  REQUIRE(p);
  CHECK(p->cameras == 2);
  CHECK(p->pose.x_m == doctest::Approx(1.01));
  CHECK(p->capture_time_s == doctest::Approx(5.01));
}

TEST_CASE("fusion: a sighting older than the window is not fused, a lost one is dropped") {
  PoseFusion f;
  REQUIRE(f.take(0, seen(4, 1.0, 1.0, 3.1, 1.0), 1.0));
  const auto late = f.take(1, seen(4, 2.0, 1.0, -3.1, 1.0), 1.0 + kFuseWindow_s + 0.01);
  REQUIRE(late);
  CHECK(late->cameras == 1);
  CHECK(late->pose.x_m == 2.0);
  // Headings fuse on the circle: 3.1 and -3.1 average near pi, not 0.
  const auto both = f.take(0, seen(4, 2.0, 1.0, 3.1, 1.0), 1.0 + kFuseWindow_s + 0.02);
  REQUIRE(both);
  CHECK(std::abs(std::abs(both->pose.heading_rad) - 3.14159) < 0.01);
  CHECK_FALSE(f.take(1, seen(4, 2.0, 1.0, 0.0, 0.0, true), 1.2));
  CHECK(f.cameras_of(4) == 1);
}

TEST_CASE("fusion: a robot lost by one camera and seen by another is reported once, by the other") {
  FrameFusion fusion;
  Poses a{1, 1.0, {seen(5, 1.0, 1.0, 0.0, 1.0)}, 0};
  Poses b{1, 1.01, {seen(5, 0.0, 0.0, 0.0, 0.0, true)}, 1};
  CHECK(fusion.take(a).size() == 1);
  CHECK(fusion.take(b).empty());  // camera 0's frames carry it
  Poses gone{2, 1.03, {seen(5, 1.0, 1.0, 0.0, 0.0, true)}, 0};
  const auto lost = fusion.take(gone);
  REQUIRE(lost.size() == 1);
  CHECK(lost[0].pose.lost);
}

TEST_CASE("fusion: two obstacles of two cameras within the merge radius are one") {
  const std::vector<std::vector<Circle>> lists = {{{1.0, 1.0, 0.2}, {3.0, 1.0, 0.1}},
                                                  {{1.04, 1.0, 0.2}, {5.0, 5.0, 0.3}}};
  const auto merged = merge_obstacles(lists);
  REQUIRE(merged.size() == 3);
  // The smallest circle holding both: centre between them, radius = (d + r1 + r2) / 2.
  CHECK(merged[0].x_m == doctest::Approx(1.02));
  CHECK(merged[0].radius_m == doctest::Approx(0.22));
  CHECK(merged[1].x_m == 3.0);
  CHECK(merged[2].x_m == 5.0);
  // One camera's own two circles, however close, stay two.
  const std::vector<std::vector<Circle>> one = {{{1.0, 1.0, 0.2}, {1.05, 1.0, 0.2}}};
  CHECK(merge_obstacles(one).size() == 2);
}

TEST_CASE("fusion: each camera's obstacle list replaces only its own") {
  ObstacleFusion f;
  CHECK(f.take({1.0, {{1.0, 1.0, 0.2}}, 0}).size() == 1);
  CHECK(f.take({1.1, {{1.02, 1.0, 0.2}, {4.0, 4.0, 0.1}}, 1}).size() == 2);
  CHECK(f.take({1.2, {}, 0}).size() == 2);  // camera 0 cleared its list: camera 1's two remain
  CHECK(f.take({1.3, {}, 1}).empty());
}

TEST_CASE("fusion: two cameras 0.5 m apart on one robot are gated, counted and not blended") {
  // Camera 0 sees robot 1 at x 1.00, camera 1 (calibration off) at 1.50, 13 ms later. Blended they gave 1.24 with
  // these qualities: a place neither camera saw. Camera 0 saw it first, so its sighting agrees with the
  // previous fused pose and is kept; camera 1's is refused and counted, each sighting once.
  FrameFusion fusion;
  for (int k = 0; k < 10; ++k) {
    const double t = 30.0 + k / 30.0;
    const double x = 1.0 + 0.003 * k;  // driving at 0.09 m/s: the motion allowance is not what gates
    Poses cam0{static_cast<std::uint64_t>(k), t, {seen(1, x, 1.0, 0.0, 1.0)}, 0};
    Poses cam1{static_cast<std::uint64_t>(k), t + 0.013, {seen(1, x + 0.5, 1.0, 0.0, 0.9)}, 1};
    for (const auto& frame : {cam0, cam1}) {
      const auto out = fusion.take(frame);
      REQUIRE(out.size() == 1);
      CHECK_FALSE(out[0].pose.lost);
      CHECK(out[0].cameras == 1);
      CHECK(out[0].pose.x_m == doctest::Approx(x).epsilon(1e-12));  // camera 0's, never a mean
    }
  }
  CHECK(fusion.poses().disagreements().size() == 1);
  CHECK(fusion.poses().disagreements().at(1) == 10);
  CHECK(fusion.poses().disagreements_total() == 10);
}

TEST_CASE("fusion: sightings 90 mm apart at one stamp still blend, 200 mm apart do not (the gate is 0.1 m)") {
  PoseFusion f;
  REQUIRE(f.take(0, seen(3, 1.0, 1.0, 0.0, 1.0), 1.0));
  const auto p = f.take(1, seen(3, 1.09, 1.0, 0.0, 1.0), 1.0);
  REQUIRE(p);
  CHECK(p->cameras == 2);
  CHECK(p->pose.x_m == doctest::Approx(1.045));
  CHECK(f.disagreements_total() == 0);
  const auto q = f.take(1, seen(3, 1.2, 1.0, 0.0, 1.0), 1.0);
  REQUIRE(q);
  CHECK(q->cameras == 1);
  CHECK(q->pose.x_m == 1.0);  // camera 0's: it agrees with the previous fused pose (1.045)
  CHECK(f.disagreements_total() == 1);
}

namespace {

Poses frame_of(const nlohmann::json& fj) {
  Poses frame;
  frame.camera_id = fj["camera_id"].get<std::uint16_t>();
  frame.capture_time_s = fj["capture_time_s"].get<double>();
  for (const auto& r : fj["robots"])
    frame.robots.push_back(seen(r["id"].get<std::uint16_t>(), r["x_m"].get<double>(), r["y_m"].get<double>(),
                                r["heading_rad"].get<double>(), r["quality"].get<double>(), r["lost"].get<bool>()));
  return frame;
}

constexpr double kTol = 1e-9;

void check_fused(const std::vector<FusedPose>& got, const nlohmann::json& want) {
  REQUIRE(got.size() == want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    CAPTURE(i);
    CHECK(got[i].pose.id == want[i]["id"].get<int>());
    CHECK(got[i].pose.x_m == doctest::Approx(want[i]["x_m"].get<double>()).epsilon(kTol));
    CHECK(got[i].pose.y_m == doctest::Approx(want[i]["y_m"].get<double>()).epsilon(kTol));
    CHECK(got[i].pose.heading_rad == doctest::Approx(want[i]["heading_rad"].get<double>()).epsilon(kTol));
    CHECK(got[i].pose.quality == doctest::Approx(want[i]["quality"].get<double>()).epsilon(kTol));
    CHECK(got[i].pose.lost == want[i]["lost"].get<bool>());
    CHECK(got[i].capture_time_s == doctest::Approx(want[i]["capture_time_s"].get<double>()).epsilon(kTol));
    CHECK(got[i].cameras == want[i]["cameras"].get<int>());
  }
}

void check_disagreements(const FrameFusion& fusion, const nlohmann::json& want) {
  std::vector<std::pair<int, std::uint64_t>> got;
  for (const auto& [cam, n] : fusion.poses().disagreements()) got.emplace_back(cam, n);
  std::vector<std::pair<int, std::uint64_t>> expected;
  for (const auto& e : want) expected.emplace_back(e[0].get<int>(), e[1].get<std::uint64_t>());
  CHECK(got == expected);
}

void check_pose_case(const nlohmann::json& c) {
  CAPTURE(c["name"].get<std::string>());
  FrameFusion fusion;
  REQUIRE(c["frames"].size() == c["fused"].size());
  for (std::size_t k = 0; k < c["frames"].size(); ++k) {
    CAPTURE(k);
    check_fused(fusion.take(frame_of(c["frames"][k])), c["fused"][k]);
    if (c.contains("disagreements")) check_disagreements(fusion, c["disagreements"][k]);
  }
}

void check_obstacle_case(const nlohmann::json& c) {
  CAPTURE(c["name"].get<std::string>());
  ObstacleFusion fusion;
  REQUIRE(c["lists"].size() == c["merged"].size());
  for (std::size_t k = 0; k < c["lists"].size(); ++k) {
    CAPTURE(k);
    Obstacles o;
    o.camera_id = c["lists"][k]["camera_id"].get<std::uint16_t>();
    for (const auto& x : c["lists"][k]["circles"])
      o.circles.push_back({x[0].get<double>(), x[1].get<double>(), x[2].get<double>()});
    const auto& got = fusion.take(o);
    const auto& want = c["merged"][k];
    REQUIRE(got.size() == want.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      CAPTURE(i);
      CHECK(got[i].x_m == doctest::Approx(want[i][0].get<double>()).epsilon(kTol));
      CHECK(got[i].y_m == doctest::Approx(want[i][1].get<double>()).epsilon(kTol));
      CHECK(got[i].radius_m == doctest::Approx(want[i][2].get<double>()).epsilon(kTol));
    }
  }
}

void check_clock_case(const nlohmann::json& c) {
  CAPTURE(c["name"].get<std::string>());
  ClockSync clock(c["mode"] == "estimate" ? ClockSync::Mode::estimate : ClockSync::Mode::shared);
  for (std::size_t k = 0; k < c["samples"].size(); ++k) {
    CAPTURE(k);
    const auto& sample = c["samples"][k];
    CHECK(clock.observe(sample[0].get<double>(), sample[1].get<double>()) == c["accepted"][k].get<bool>());
    const auto& want = c["offset_s"][k];
    REQUIRE(clock.offset_s().has_value() == !want.is_null());
    if (!want.is_null()) CHECK(*clock.offset_s() == doctest::Approx(want.get<double>()).epsilon(kTol));
  }
}

nlohmann::json vectors() {
  std::ifstream in(FUSION_VECTORS_PATH);
  REQUIRE(in);
  return nlohmann::json::parse(in);
}

}  // namespace

// The Python API's port (python/jetswarm/fusion.py) is checked against the same file (tests/python/test_fusion.py):
// both implementations give these outputs for these inputs, so they agree.
TEST_CASE("fusion: the shared test vectors (fusion_vectors.json) give the fused poses and obstacles they list") {
  const auto v = vectors();
  REQUIRE(v["pose_cases"].size() >= 6);
  for (const auto& c : v["pose_cases"]) check_pose_case(c);
  REQUIRE(v["obstacle_cases"].size() >= 2);
  for (const auto& c : v["obstacle_cases"]) check_obstacle_case(c);
}

// The viewers' clocks are the robots' (bus/clock_sync.hpp); the Python port (python/jetswarm/clock_sync.py) checks
// the same cases.
TEST_CASE("clock sync: the shared test vectors (fusion_vectors.json clock_cases) give the answers they list") {
  const auto v = vectors();
  REQUIRE(v["clock_cases"].size() >= 2);
  for (const auto& c : v["clock_cases"]) check_clock_case(c);
}

// Detection and tracking on frames rendered with known poses (issue 5, "Must show").
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"
#include "scene.hpp"

using namespace jetswarm;
using namespace jetswarm::vision;

namespace {

struct World {
  CameraModel camera = test::camera_720p();
  FloorFrame floor = test::floor_frame();
  VisionConfig config = test::config();
  Renderer renderer{camera, floor};
  RenderOptions options = RenderOptions::from_config(config);
};

World& world() {
  static World w;  // building the renderer traces every pixel once
  return w;
}

const bus::RobotPose& pose_of(const FrameResult& r, std::uint16_t id) {
  for (const auto& p : r.poses)
    if (p.id == id) return p;
  throw std::runtime_error("no pose for robot " + std::to_string(id));
}

double heading_error_deg(double a, double b) { return std::abs(wrap_angle(a - b)) * 180.0 / kPi; }

// Every robot of `robots` is found in `r` within 5 mm and 1 degree of where it was rendered.
void check_all_found(const FrameResult& r, const std::vector<RenderedRobot>& robots) {
  for (const auto& truth : robots) {
    const auto& p = pose_of(r, truth.id);
    CAPTURE(truth.id);
    REQUIRE_FALSE(p.lost);
    CHECK(std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m) < 0.005);
    CHECK(heading_error_deg(p.heading_rad, truth.heading_rad) < 1.0);
  }
}

}  // namespace

TEST_CASE("poses within 5 mm and 1 degree across the arena, with blur, noise and a 25 % lighting change") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> heading(-kPi, kPi);
  double worst_pos_m = 0.0;
  double worst_heading_deg = 0.0;
  double worst_quality = 1.0;
  int frames = 0;
  // The robots' axle centres keep 0.10 m from the arena's edge (a body radius and a margin).
  const double xs[] = {0.10, 0.70, 1.25, 1.80, 2.40};
  const double ys[] = {0.10, 0.55, 1.00, 1.45, 1.90};
  const double blurs[] = {0.0, 0.8, 1.2};
  const double gains[] = {1.0, 0.75, 1.25};
  for (const double blur : blurs) {
    for (const double gain : gains) {
      RenderOptions o = w.options;
      o.blur_sigma_px = blur;
      o.lighting_gain = gain;
      o.lighting_gradient = 0.2;
      o.noise_sigma = 3.0;
      for (std::size_t k = 0; k < 25; k += 3) {
        // Three robots per frame at grid points far enough apart.
        std::vector<RenderedRobot> robots;
        for (std::uint16_t id = 1; id <= 3; ++id) {
          const std::size_t cell = (k + 8u * id) % 25u;
          robots.push_back({id, xs[cell % 5], ys[cell / 5], heading(rng)});
        }
        o.seed = static_cast<std::uint64_t>(++frames);
        const cv::Mat frame = w.renderer.render(robots, {}, o);
        pipeline.reset();  // each frame acquired from scratch: no help from the tracker
        const auto r = pipeline.process(frame, frames * 0.033);
        for (const auto& truth : robots) {
          const auto& p = pose_of(r, truth.id);
          CAPTURE(blur);
          CAPTURE(gain);
          CAPTURE(truth.x_m);
          CAPTURE(truth.y_m);
          REQUIRE_FALSE(p.lost);
          worst_pos_m = std::max(worst_pos_m, std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m));
          worst_heading_deg = std::max(worst_heading_deg, heading_error_deg(p.heading_rad, truth.heading_rad));
          worst_quality = std::min(worst_quality, p.quality);
        }
      }
    }
  }
  MESSAGE("worst position error " << worst_pos_m * 1000.0 << " mm, worst heading error " << worst_heading_deg
                                  << " deg over " << frames << " frames; lowest quality " << worst_quality);
  CHECK(worst_pos_m < 0.005);
  CHECK(worst_heading_deg < 1.0);
  // Whole tags are not taken for hidden ones: quality 0.6 is an estimated 10 % hidden (max_hidden_share 0.25).
  CHECK(worst_quality > 0.6);
}

TEST_CASE("without the tag-height correction the same robots would be off by centimetres (parallax)") {
  // Guards the test above against a renderer and pipeline that agree by ignoring height.
  auto& w = world();
  const FloorMapper mapper(w.camera, w.floor);
  const Vec2 p(2.3, 1.8);
  const auto px = mapper.to_pixel(p, 0.10);
  const auto at_floor = mapper.to_floor(px, 0.0);
  REQUIRE(at_floor);
  CHECK((*at_floor - p).norm() > 0.03);
}

TEST_CASE("two robots side by side, bodies 2 cm apart, are told apart") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  const std::vector<RenderedRobot> robots = {{1, 1.00, 1.00, 0.3}, {2, 1.00, 1.18, 0.3}, {3, 1.18, 1.09, -2.8}};
  RenderOptions o = w.options;
  o.blur_sigma_px = 1.2;
  o.noise_sigma = 3.0;
  for (int i = 0; i < 5; ++i) {
    o.seed = static_cast<std::uint64_t>(i + 1);
    check_all_found(pipeline.process(w.renderer.render(robots, {}, o), i * 0.033), robots);
  }
}

TEST_CASE("robots at the image's edges and corners are found") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  const FloorMapper mapper(w.camera, w.floor);
  // Floor points whose tags appear about 35 px inside each image corner.
  const cv::Point2d corners_px[] = {{40, 40}, {1240, 40}, {40, 680}, {1240, 680}};
  for (const auto& c : corners_px) {
    const auto p = mapper.to_floor(c, 0.10);
    REQUIRE(p);
    const std::vector<RenderedRobot> robots = {{1, p->x(), p->y(), 1.0}};
    pipeline.reset();
    const auto r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.0);
    const auto& got = pose_of(r, 1);
    CAPTURE(c);
    REQUIRE_FALSE(got.lost);
    CHECK(std::hypot(got.x_m - p->x(), got.y_m - p->y()) < 0.005);
    CHECK(heading_error_deg(got.heading_rad, 1.0) < 1.0);
  }
}

TEST_CASE("a missing tag gives no pose rather than a wrong one") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  // Robot 1's front (red) tag covered; robot 2 wears no red but stands close.
  std::vector<RenderedRobot> robots = {{1, 1.0, 1.0, 0.0}, {2, 1.06, 1.0, 0.0}};
  robots[0].front_tag_visible = false;
  const auto r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.0);
  CHECK(pose_of(r, 1).lost);
  CHECK(pose_of(r, 1).quality == 0.0);
  CHECK_FALSE(pose_of(r, 2).lost);
  CHECK(pose_of(r, 3).lost);  // configured but not in the arena: flagged, not left out
  CHECK(r.poses.size() == 3);
}

TEST_CASE("tracking follows moving robots with windows only, and re-acquires after a gap") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  RenderOptions o = w.options;
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.8;
  const double dt = 1.0 / 30.0;
  double worst_m = 0.0;
  int full_searches_while_tracking = 0;
  for (int i = 0; i < 60; ++i) {
    const double t = i * dt;
    // Robot 1 drives a circle at 0.3 m/s; robot 2 a straight line at 0.4 m/s; robot 3 turns on the spot.
    std::vector<RenderedRobot> robots = {
        {1, 1.25 + 0.5 * std::cos(0.6 * t), 1.0 + 0.5 * std::sin(0.6 * t), 0.6 * t + kPi / 2},
        {2, 0.3 + 0.4 * t, 0.4, 0.0},
        {3, 2.0, 1.6, 2.0 * t}};
    const bool gap = i >= 30 && i < 45;  // robot 2 hidden for 0.5 s: longer than lost_after_s
    if (gap) robots.erase(robots.begin() + 1);
    o.seed = static_cast<std::uint64_t>(i + 1);
    const auto r = pipeline.process(w.renderer.render(robots, {}, o), t);
    // Frame 0 acquires; robot 2's absence (frames 30-44) and return are searched for; the rest is windows.
    if (r.full_frame_search && i > 0 && (i < 30 || i >= 48)) ++full_searches_while_tracking;
    for (const auto& truth : robots) {
      const auto& p = pose_of(r, truth.id);
      CAPTURE(i);
      CAPTURE(truth.id);
      REQUIRE_FALSE(p.lost);
      worst_m = std::max(worst_m, std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m));
    }
    if (gap) {
      CHECK(pose_of(r, 2).lost);
      CHECK(pose_of(r, 2).quality < 1.0);
    }
    if (i == 44) CHECK(pose_of(r, 2).quality == 0.0);  // 0.47 s unseen: past lost_after_s (0.3 s)
  }
  CHECK(worst_m < 0.005);
  CHECK(full_searches_while_tracking == 0);
  CHECK(pipeline.stats().tracks_dropped == 1);
}

TEST_CASE("a detection farther than the robot can move is rejected by the tracker") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  std::vector<RenderedRobot> robots = {{1, 1.0, 1.0, 0.0}};
  auto r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.0);
  REQUIRE_FALSE(pose_of(r, 1).lost);
  // One frame later the same tags appear 0.5 m away: 15 m/s, far above max_speed_mps.
  robots[0].x_m = 1.5;
  r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.033);
  CHECK(pose_of(r, 1).lost);
  CHECK(pose_of(r, 1).x_m == doctest::Approx(1.0).epsilon(0.01));
  CHECK(pipeline.stats().rejected_jumps >= 1);
  // Once the track has been dropped (lost_after_s), the robot is acquired where it now is.
  r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.5);
  CHECK_FALSE(pose_of(r, 1).lost);
  CHECK(pose_of(r, 1).x_m == doctest::Approx(1.5).epsilon(0.01));
}

TEST_CASE("obstacles become circles in metres, published when they change") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  std::vector<RenderedObstacle> obstacles = {{0.6, 1.4, 0.10}, {1.9, 0.6, 0.15}};
  const std::vector<RenderedRobot> robots = {{1, 1.2, 1.0, 0.0}};
  RenderOptions o = w.options;
  o.noise_sigma = 3.0;
  o.blur_sigma_px = 1.0;
  auto r = pipeline.process(w.renderer.render(robots, obstacles, o), 0.0);
  REQUIRE(r.obstacles.size() == 2);
  CHECK(r.obstacles_changed);
  for (std::size_t i = 0; i < 2; ++i) {
    // Sorted by x: same order as given.
    CHECK(std::hypot(r.obstacles[i].x_m - obstacles[i].x_m, r.obstacles[i].y_m - obstacles[i].y_m) < 0.01);
    CHECK(r.obstacles[i].radius_m == doctest::Approx(obstacles[i].radius_m).epsilon(0.08));
  }
  bool changed_again = false;
  for (int i = 1; i <= 30; ++i)
    changed_again |= pipeline.process(w.renderer.render(robots, obstacles, o), i * 0.033).obstacles_changed;
  CHECK_FALSE(changed_again);  // noise alone never republishes
  obstacles[0].x_m += 0.1;
  bool changed = false;
  for (int i = 31; i <= 50; ++i)
    changed |= pipeline.process(w.renderer.render(robots, obstacles, o), i * 0.033).obstacles_changed;
  CHECK(changed);
}

TEST_CASE("ArUco tags: one marker per robot gives its id and heading") {
  auto& w = world();
  VisionConfig cfg = vision::test::config();
  cfg.tags.kind = TagKind::aruco;
  cfg.tags.aruco_size_m = 0.08;
  for (std::size_t i = 0; i < cfg.robots.size(); ++i) cfg.robots[i].aruco_id = static_cast<int>(10 + i);
  Pipeline pipeline(w.camera, w.floor, cfg);
  RenderOptions o = RenderOptions::from_config(cfg);
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.8;
  const std::vector<RenderedRobot> robots = {{1, 0.5, 0.5, 0.4}, {2, 1.3, 1.1, -2.0}, {3, 2.1, 1.6, 3.0}};
  check_all_found(pipeline.process(w.renderer.render(robots, {}, o), 0.0), robots);
}

TEST_CASE("a frame of another size is refused by the pipeline, not an exception") {
  auto& w = world();
  Pipeline pipeline(w.camera, w.floor, w.config);
  const std::vector<RenderedRobot> robots = {{1, 1.0, 1.0, 0.0}};
  auto r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.0);
  REQUIRE_FALSE(pose_of(r, 1).lost);
  // The track's window lies near (1.0, 1.0), far outside a 320x200 frame.
  const cv::Mat small(200, 320, CV_8UC3, cv::Scalar(90, 90, 90));
  FrameResult refused;
  CHECK_NOTHROW(refused = pipeline.process(small, 0.033));
  CHECK(refused.refused);
  CHECK(pose_of(refused, 1).lost);
  CHECK(pose_of(refused, 1).x_m == doctest::Approx(1.0).epsilon(0.01));
  const cv::Mat grey(720, 1280, CV_8UC1, cv::Scalar(90));
  CHECK(pipeline.process(grey, 0.066).refused);
  CHECK(pipeline.stats().refused_frames == 2);
  r = pipeline.process(w.renderer.render(robots, {}, w.options), 0.1);
  CHECK_FALSE(r.refused);
  CHECK_FALSE(pose_of(r, 1).lost);
  CHECK(r.frame_seq == 2);
}

namespace {

struct ObstacleScore {
  double centre_mean_m = 0.0;
  double centre_max_m = 0.0;
  double radius_max_m = 0.0;
  double robot_mean_m = 0.0;
  int obstacles = 0;
};

// Cylinders of height h (walls drawn) at the image's corners, edge middles and centre, radii 6 to
// 14 cm, with three robots between them; the pipeline configured with `config_extra`.
ObstacleScore score_cylinders(double h, const std::string& config_extra) {
  auto& w = world();
  // period_frames = 1: every frame looks for obstacles (each layout is a new scene).
  const VisionConfig cfg = test::config("height_m = " + std::to_string(h) + "\nperiod_frames = 1\n" + config_extra);
  Pipeline pipeline(w.camera, w.floor, cfg);
  pipeline.set_always_full_frame(true);
  RenderOptions o = RenderOptions::from_config(cfg);
  o.obstacle_walls = true;  // the world has walls, whatever the pipeline is told
  o.obstacle_height_m = h;
  o.blur_sigma_px = 0.8;
  o.noise_sigma = 3.0;
  const FloorMapper mapper(w.camera, w.floor);
  const std::vector<std::vector<cv::Point2d>> layouts = {{{150, 120}, {1130, 120}, {150, 600}, {1130, 600}},
                                                         {{640, 105}, {640, 615}, {105, 360}, {1175, 360}, {640, 360}}};
  const std::vector<std::vector<RenderedRobot>> robot_layouts = {
      {{1, 0.8, 1.0, 0.3}, {2, 1.25, 0.55, 2.0}, {3, 1.7, 1.45, -1.0}},
      {{1, 0.6, 0.6, 0.3}, {2, 1.9, 1.4, 2.0}, {3, 0.65, 1.45, -1.0}}};
  const double radii[] = {0.06, 0.10, 0.14, 0.08, 0.12};
  ObstacleScore score;
  double robot_sum = 0.0;
  int robots = 0;
  for (std::size_t l = 0; l < layouts.size(); ++l) {
    std::vector<RenderedObstacle> obstacles;
    for (std::size_t i = 0; i < layouts[l].size(); ++i) {
      const auto c = mapper.to_floor(layouts[l][i], h);
      REQUIRE(c);
      obstacles.push_back({c->x(), c->y(), radii[i], h});
    }
    o.seed = l + 1;
    const auto r = pipeline.process(w.renderer.render(robot_layouts[l], obstacles, o),
                                    10.0 * static_cast<double>(l));  // tracks dropped between layouts
    CAPTURE(h);
    CAPTURE(l);
    REQUIRE(r.obstacles.size() == obstacles.size());
    for (const auto& truth : obstacles) {
      const auto got = std::min_element(r.obstacles.begin(), r.obstacles.end(), [&](const auto& a, const auto& b) {
        return std::hypot(a.x_m - truth.x_m, a.y_m - truth.y_m) < std::hypot(b.x_m - truth.x_m, b.y_m - truth.y_m);
      });
      const double e = std::hypot(got->x_m - truth.x_m, got->y_m - truth.y_m);
      score.centre_mean_m += e;
      score.centre_max_m = std::max(score.centre_max_m, e);
      score.radius_max_m = std::max(score.radius_max_m, std::abs(got->radius_m - truth.radius_m));
      ++score.obstacles;
    }
    for (const auto& truth : robot_layouts[l]) {
      const auto& p = pose_of(r, truth.id);
      CAPTURE(truth.id);
      REQUIRE_FALSE(p.lost);
      robot_sum += std::hypot(p.x_m - truth.x_m, p.y_m - truth.y_m);
      ++robots;
    }
  }
  score.centre_mean_m /= score.obstacles;
  score.robot_mean_m = robot_sum / robots;
  return score;
}

}  // namespace

TEST_CASE("cylindrical obstacles with walls: centre within 3 mm mean and 6 mm max, radius within 3 mm") {
  for (const double h : {0.05, 0.15, 0.30}) {
    const auto s = score_cylinders(h, "");
    MESSAGE("height " << h << " m: centre error mean " << 1e3 * s.centre_mean_m << " mm, max " << 1e3 * s.centre_max_m
                      << " mm, radius error max " << 1e3 * s.radius_max_m << " mm over " << s.obstacles
                      << " obstacles; robots " << 1e3 * s.robot_mean_m << " mm mean");
    CAPTURE(h);
    CHECK(s.centre_mean_m < 0.003);
    CHECK(s.centre_max_m < 0.006);
    CHECK(s.radius_max_m < 0.003);
    CHECK(s.robot_mean_m < 0.0002);
  }
}

TEST_CASE("mapping a walled cylinder's whole outline to its top plane would be centimetres off") {
  // Guards the test above: the renderer draws walls that matter. walls = false tells the pipeline
  // that only the top wears the colour, which is the old flat-disc model.
  const auto s = score_cylinders(0.30, "walls = false\n");
  MESSAGE("flat model on walled cylinders: centre error max " << 1e3 * s.centre_max_m << " mm, radius error max "
                                                              << 1e3 * s.radius_max_m << " mm");
  CHECK(s.centre_max_m > 0.015);
  CHECK(s.radius_max_m > 0.008);
}

TEST_CASE("at 1920x1080 the whole-frame search runs at a third of the size and finds robots as precisely") {
  // acquisition_scale = 0 picks 3 here (a 5 cm tag is about 24 px across); the robots are measured
  // at full resolution in windows, so the accuracy is the 720p one.
  const CameraModel camera = test::camera_720p().scaled_to({1920, 1080});
  const FloorFrame floor = test::floor_frame();
  const VisionConfig cfg = test::config();
  const Renderer renderer(camera, floor);
  RenderOptions o = RenderOptions::from_config(cfg);
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 3.0;
  o.supersampling = 2;
  Pipeline pipeline(camera, floor, cfg);
  const FloorMapper mapper(camera, floor);
  double worst_m = 0.0;
  int n = 0;
  for (const auto& corner : {cv::Point2d(80, 80), cv::Point2d(1840, 1000), cv::Point2d(960, 540)}) {
    const auto p = mapper.to_floor(corner, 0.10);
    REQUIRE(p);
    const std::vector<RenderedRobot> robots = {{1, p->x(), p->y(), 0.7}, {2, 1.25, 0.3, -2.0}, {3, 0.4, 1.7, 2.5}};
    o.seed = static_cast<std::uint64_t>(++n);
    pipeline.reset();
    const auto r = pipeline.process(renderer.render(robots, {}, o), 10.0 * n);
    CHECK(r.full_frame_search);
    for (const auto& truth : robots) {
      const auto& got = pose_of(r, truth.id);
      CAPTURE(truth.id);
      CAPTURE(corner);
      REQUIRE_FALSE(got.lost);
      worst_m = std::max(worst_m, std::hypot(got.x_m - truth.x_m, got.y_m - truth.y_m));
      CHECK(heading_error_deg(got.heading_rad, truth.heading_rad) < 0.5);
    }
  }
  MESSAGE("1080p: worst position error " << 1e3 * worst_m << " mm");
  CHECK(worst_m < 0.0005);
}

TEST_CASE("several cameras: messages carry the camera id, and quality fades to 0 towards the image border") {
  auto& w = world();
  VisionConfig cfg = w.config;
  cfg.camera.id = 3;
  cfg.camera.border_fade_px = 200.0;
  Pipeline faded(w.camera, w.floor, cfg);
  Pipeline plain(w.camera, w.floor, w.config);
  const FloorMapper mapper(w.camera, w.floor);
  // The same robot at 640 px (centre) and 60 px from the left edge: full quality inside, faded near the edge.
  double q_centre = 0.0, q_edge = 0.0, q_edge_plain = 0.0;
  for (const double u : {640.0, 60.0}) {
    const auto p = mapper.to_floor(cv::Point2d(u, 360.0), 0.10);
    REQUIRE(p);
    const std::vector<RenderedRobot> robots = {{1, p->x(), p->y(), 0.0}};
    const auto frame = w.renderer.render(robots, {}, w.options);
    faded.reset();
    plain.reset();
    const auto r = faded.process(frame, 0.0);
    CHECK(r.poses_message().camera_id == 3);
    CHECK(r.obstacles_message().camera_id == 3);
    const auto& got = pose_of(r, 1);
    REQUIRE_FALSE(got.lost);
    (u > 300 ? q_centre : q_edge) = got.quality;
    if (u < 300) q_edge_plain = pose_of(plain.process(frame, 0.0), 1).quality;
  }
  CHECK(q_edge_plain > 0.5);
  CHECK(q_centre > 0.5);               // 640 px from every edge: no fade
  CHECK(q_edge < 0.4 * q_edge_plain);  // the tags' edge is ~45 px from the border: ~0.23 of the 200 px fade
  CHECK(q_edge > 0.0);
}

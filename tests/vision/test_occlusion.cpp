// A tag partly hidden behind an obstacle (issue 32, item 3): the quality falls as more of it is hidden,
// and a tag hidden past [tags] max_hidden_share gives no pose.
#include <doctest/doctest.h>

#include <cmath>
#include <string>

#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"
#include "scene.hpp"

using namespace jetswarm;
using namespace jetswarm::vision;

namespace {

// The share of a tag disc (centre c, radius r, at height z) that a solid cylinder hides from the camera at
// `cam`: the test's own geometry, sampled on a 60 x 60 grid over the disc.
double hidden_truth(const cv::Vec3d& cam, const Vec2& c, double r, double z, const RenderedObstacle& ob) {
  int inside = 0, hidden = 0;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) {
      const Vec2 p = c + r * Vec2(-1.0 + (i + 0.5) / 30.0, -1.0 + (j + 0.5) / 30.0);
      if ((p - c).squaredNorm() > r * r) continue;
      ++inside;
      // Along the ray from p to the camera, the stretch below the cylinder's top.
      const double t = (ob.height_m - z) / (cam[2] - z);
      const Vec2 top(p.x() + t * (cam[0] - p.x()), p.y() + t * (cam[1] - p.y()));
      const Vec2 o(ob.x_m, ob.y_m);
      const Vec2 d = top - p;
      const double s = std::clamp((o - p).dot(d) / d.squaredNorm(), 0.0, 1.0);
      hidden += (p + s * d - o).norm() <= ob.radius_m ? 1 : 0;
    }
  return static_cast<double>(hidden) / inside;
}

struct Scene {
  CameraModel camera = test::camera_720p();
  FloorFrame floor = test::floor_frame();
  VisionConfig config = test::config();
  Renderer renderer{camera, floor};
  cv::Vec3d cam = FloorMapper(camera, floor).camera_centre_m();
  RenderedRobot robot{1, 2.05, 1.55, kPi / 2};  // 1 m from the point under the camera; front tag at +y
  Vec2 front() const { return {robot.x_m, robot.y_m + 0.5 * config.tags.spacing_m}; }
  Vec2 back() const { return {robot.x_m, robot.y_m - 0.5 * config.tags.spacing_m}; }
  // A 0.40 m cylinder of radius 0.10 between the robot and the camera, slid sideways by s (metres).
  RenderedObstacle cylinder(double s) const {
    const Vec2 to_cam = (Vec2(cam[0], cam[1]) - Vec2(robot.x_m, robot.y_m)).normalized();
    const Vec2 side(-to_cam.y(), to_cam.x());
    const Vec2 c = Vec2(robot.x_m, robot.y_m) + 0.20 * to_cam + s * side;
    return {c.x(), c.y(), 0.10, 0.40};
  }
  double hidden(double s) const {
    const double r = 0.5 * config.tags.diameter_m, z = config.tags.height_m;
    return std::max(hidden_truth(cam, front(), r, z, cylinder(s)), hidden_truth(cam, back(), r, z, cylinder(s)));
  }
  // The slide at which `share` of the more hidden tag is hidden (bisection: hidden grows as s falls).
  double slide_for(double share) const {
    double lo = -0.05, hi = 0.40;  // hidden(hi) = 0
    for (int k = 0; k < 40; ++k) {
      const double mid = 0.5 * (lo + hi);
      (hidden(mid) > share ? lo : hi) = mid;
    }
    return hi;
  }
};

// Robot 1's pose when `share` of a tag is hidden: acquired on that frame (tracked = false), or tracked from
// an unhidden frame 1/30 s before.
bus::RobotPose pose_when_hidden(const Scene& sc, const RenderOptions& o, double share, bool tracked) {
  Pipeline pipeline(sc.camera, sc.floor, sc.config);
  const std::vector<RenderedRobot> robots = {sc.robot};
  double t = 0.0;
  if (tracked) {
    REQUIRE_FALSE(pipeline.process(sc.renderer.render(robots, {}, o), t).poses[0].lost);
    t += 1.0 / 30.0;
  }
  const std::vector<RenderedObstacle> obstacles = {sc.cylinder(sc.slide_for(share))};
  return pipeline.process(sc.renderer.render(robots, obstacles, o), t).poses[0];
}

}  // namespace

TEST_CASE("a tag hidden 0-50 % behind a cylinder: quality falls as more is hidden, no pose past max_hidden_share") {
  // A 0.40 m cylinder between the camera and a robot 1 m from the point under it, slid sideways across
  // its back tag in steps of 5 % hidden (the share from the test's own ray geometry).
  const Scene sc;
  RenderOptions o = RenderOptions::from_config(sc.config);
  o.blur_sigma_px = 0.8;
  o.noise_sigma = 2.0;
  o.supersampling = 2;
  const double limit = sc.config.tags.max_hidden_share;
  for (const bool tracked : {false, true}) {
    CAPTURE(tracked);
    double last_quality = 2.0;
    bool was_lost = false;
    for (int k = 0; k <= 10; ++k) {
      const double share = 0.05 * k;
      CAPTURE(share);
      const auto p = pose_when_hidden(sc, o, share, tracked);
      const std::string seen = p.lost ? std::string("lost") : "quality " + std::to_string(p.quality);
      MESSAGE(std::string(tracked ? "tracked, " : "acquired, ") << 100 * share << " % hidden: " << seen);
      if (share <= 0.15) REQUIRE_FALSE(p.lost);  // the estimate reads a few per cent above the truth
      if (share >= limit + 0.05) CHECK(p.lost);  // past the documented share (and the estimate's spread)
      if (was_lost) CHECK(p.lost);               // once lost, more hidden stays lost
      was_lost = p.lost;
      if (p.lost) continue;
      CHECK(p.quality < last_quality);  // strictly falling with every 5 % more hidden
      if (share == 0.0) CHECK(p.quality > 0.8);
      CHECK(std::hypot(p.x_m - sc.robot.x_m, p.y_m - sc.robot.y_m) < 0.005);
      last_quality = p.quality;
    }
  }
}

#include "jetswarm/sim/rendered_camera.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"

namespace jetswarm::sim {

namespace {

// Tag colour pairs the vision config defines (front, back), one per robot.
constexpr const char* kPairs[][2] = {{"red", "blue"},    {"yellow", "magenta"}, {"orange", "cyan"},
                                     {"blue", "yellow"}, {"magenta", "orange"}, {"cyan", "red"}};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct RenderedCamera::Impl {
  vision::CameraModel camera;
  vision::FloorFrame floor;
  vision::VisionConfig config;
  std::unique_ptr<vision::Renderer> renderer;
  std::unique_ptr<vision::Pipeline> pipeline;
  vision::RenderOptions options;
  std::vector<vision::RenderedObstacle> obstacles;
  vision::FrameResult last;
  double render_s = 0.0;
  std::string placement;
};

RenderedCamera::RenderedCamera(const Scenario& sc) : impl_(std::make_unique<Impl>()) {
  if (sc.robots.size() > std::size(kPairs))
    throw std::runtime_error("--render draws colour tags for at most 6 robots; this scenario has " +
                             std::to_string(sc.robots.size()));
  // The scenario's extent: starts, goals, obstacles.
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  auto include = [&](double x, double y, double r) {
    x0 = std::min(x0, x - r);
    y0 = std::min(y0, y - r);
    x1 = std::max(x1, x + r);
    y1 = std::max(y1, y + r);
  };
  for (const auto& r : sc.robots) include(r.start.x_m, r.start.y_m, 0.0);
  for (const auto& g : sc.groups)
    if (const auto* goal = std::get_if<control::GoalTask>(&g.task)) include(goal->goal.x(), goal->goal.y(), 0.0);
  for (const auto& o : sc.obstacles) include(o.center.x(), o.center.y(), o.radius_m);
  const double margin = 0.6;
  x0 -= margin;
  y0 -= margin;
  x1 += margin;
  y1 += margin;

  auto& c = impl_->camera;
  c.camera_matrix = cv::Matx33d(820.0, 0.0, 641.3, 0.0, 818.5, 358.7, 0.0, 0.0, 1.0);
  c.distortion = {-0.28, 0.09, 0.0008, -0.0005, -0.01};  // a wide USB lens: strong barrel distortion
  c.image_size = {1280, 720};
  // Height that fits the extent, with 10 % to spare for the distorted corners.
  const double h = 1.1 * std::max((x1 - x0) / 2.0 / (640.0 / 820.0), (y1 - y0) / 2.0 / (360.0 / 818.5));
  impl_->floor = vision::FloorFrame::looking_down(0.5 * (x0 + x1), 0.5 * (y0 + y1), h);
  impl_->placement = "camera " + std::to_string(h).substr(0, 4) + " m above (" +
                     std::to_string(0.5 * (x0 + x1)).substr(0, 5) + ", " +
                     std::to_string(0.5 * (y0 + y1)).substr(0, 5) + "), 1280x720, " +
                     std::to_string(1000.0 * h / 820.0).substr(0, 4) + " mm per pixel";
  impl_->placement += ", tags " + std::to_string(std::max(0.05, 15.0 * h / 820.0) * 100.0).substr(0, 4) + " cm";

  // Tags at least 15 pixels across, as one would print them for a camera this high (5 cm at 2.5 m).
  const double mm_per_px = 1000.0 * h / 820.0;
  const double tag_m = std::max(0.05, 15.0 * mm_per_px / 1000.0);
  std::string text = "[tags]\ndiameter_m = " + std::to_string(tag_m) + "\nspacing_m = " + std::to_string(1.4 * tag_m) +
                     "\nheight_m = 0.10\n";
  for (std::size_t i = 0; i < sc.robots.size(); ++i)
    text += "[[robots]]\nid = " + std::to_string(sc.robots[i].id) + "\nfront = \"" + kPairs[i][0] + "\"\nback = \"" +
            kPairs[i][1] + "\"\n";
  text += "[obstacles]\ncolor = \"green\"\n";
  auto cfg = vision::parse_vision_config(text, "swarm-sim --render");
  if (!cfg) throw std::runtime_error(cfg.error().message);
  impl_->config = cfg.value();
  impl_->options = vision::RenderOptions::from_config(impl_->config);
  impl_->options.blur_sigma_px = 0.8;
  impl_->options.noise_sigma = 2.0;
  impl_->options.supersampling = 1;  // real time: one ray per pixel
  impl_->options.seed = sc.seed;
  for (const auto& o : sc.obstacles) impl_->obstacles.push_back({o.center.x(), o.center.y(), o.radius_m});
  impl_->renderer = std::make_unique<vision::Renderer>(impl_->camera, impl_->floor);
  impl_->pipeline = std::make_unique<vision::Pipeline>(impl_->camera, impl_->floor, impl_->config);
}

RenderedCamera::~RenderedCamera() = default;

bus::Poses RenderedCamera::capture(const bus::Poses& truth) {
  std::vector<vision::RenderedRobot> robots;
  for (const auto& r : truth.robots) robots.push_back({r.id, r.x_m, r.y_m, r.heading_rad, true, true});
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat frame = impl_->renderer->render(robots, impl_->obstacles, impl_->options);
  impl_->render_s = seconds_since(t0);
  impl_->last = impl_->pipeline->process(frame, truth.capture_time_s);
  impl_->last.frame_seq = truth.frame_seq;
  return impl_->last.poses_message();
}

bus::Obstacles RenderedCamera::obstacles() const { return impl_->last.obstacles_message(); }
bool RenderedCamera::obstacles_changed() const { return impl_->last.obstacles_changed; }
double RenderedCamera::last_process_time_s() const { return impl_->last.process_time_s; }
double RenderedCamera::last_render_time_s() const { return impl_->render_s; }
std::string RenderedCamera::describe() const { return impl_->placement; }

}  // namespace jetswarm::sim

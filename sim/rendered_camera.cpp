#include "jetswarm/sim/rendered_camera.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"

namespace jetswarm::sim {

namespace {

// Tag colour pairs the vision config defines (front, back), one per robot; more robots get ArUco markers.
constexpr const char* kPairs[][2] = {{"red", "blue"},    {"yellow", "magenta"}, {"orange", "cyan"},
                                     {"blue", "yellow"}, {"magenta", "orange"}, {"cyan", "red"}};
constexpr std::size_t kMaxArucoRobots = 50;  // DICT_4X4_50

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double focal_of(const SimCamera& c) { return c.focal_px > 0.0 ? c.focal_px : 0.64 * c.width_px; }
// Floor metres per pixel at the image centre.
double m_per_px(const SimCamera& c) { return c.height_m / focal_of(c); }

// A camera looking down on [x0, x1] x [y0, y1] from the height that fits it, with 10 % to spare.
SimCamera fitting(int id, double x0, double y0, double x1, double y1, int w, int h, double focal = 0.0) {
  SimCamera c;
  c.id = id;
  c.width_px = w;
  c.height_px = h;
  c.focal_px = focal;
  const double f = focal_of(c);
  c.x_m = 0.5 * (x0 + x1);
  c.y_m = 0.5 * (y0 + y1);
  c.height_m = 1.1 * std::max((x1 - x0) / 2.0 / (0.5 * w / f), (y1 - y0) / 2.0 / (0.5 * h / f));
  return c;
}

}  // namespace

std::array<double, 4> render_extent(const Scenario& sc) {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  auto include = [&](double x, double y, double r) {
    x0 = std::min(x0, x - r);
    y0 = std::min(y0, y - r);
    x1 = std::max(x1, x + r);
    y1 = std::max(y1, y + r);
  };
  for (const auto& r : sc.robots) include(r.start.x_m, r.start.y_m, 0.0);
  for (const auto& g : sc.groups) {
    if (const auto* goal = std::get_if<control::GoalTask>(&g.task)) include(goal->goal.x(), goal->goal.y(), 0.0);
    if (const auto* path = std::get_if<control::PolylineReference>(&g.task))
      for (const auto& p : path->waypoints()) include(p.x(), p.y(), 0.0);
  }
  for (const auto& o : sc.obstacles) include(o.center.x(), o.center.y(), o.radius_m);
  const double margin = 0.6;
  return {x0 - margin, y0 - margin, x1 + margin, y1 + margin};
}

std::vector<SimCamera> render_cameras(const Scenario& sc) {
  if (!sc.camera.cameras.empty()) return sc.camera.cameras;
  const auto [x0, y0, x1, y1] = render_extent(sc);
  if (sc.camera.count == 1) {
    auto c = fitting(0, x0, y0, x1, y1, 1280, 720, 820.0);  // the one-camera scenarios' camera, as before
    c.cx_px = 641.3;
    c.cy_px = 358.7;
    return {c};
  }
  const int cols = sc.camera.count == 2 && (y1 - y0) > (x1 - x0) ? 1 : 2;
  const int rows = sc.camera.count / cols;
  const double half = 0.5 * sc.camera.overlap_m;
  std::vector<SimCamera> out;
  for (int r = 0; r < rows; ++r)
    for (int col = 0; col < cols; ++col) {
      // The cell, reaching half the strip into each neighbour: neighbours' views overlap by overlap_m.
      const double cx0 = x0 + (x1 - x0) * col / cols - (col > 0 ? half : 0.0);
      const double cx1 = x0 + (x1 - x0) * (col + 1) / cols + (col + 1 < cols ? half : 0.0);
      const double cy0 = y0 + (y1 - y0) * r / rows - (r > 0 ? half : 0.0);
      const double cy1 = y0 + (y1 - y0) * (r + 1) / rows + (r + 1 < rows ? half : 0.0);
      const int id = static_cast<int>(out.size());
      auto c = fitting(id, cx0, cy0, cx1, cy1, sc.camera.width_px, sc.camera.height_px);
      // Each its own lens (a few per cent apart, as two units of one model are) and calibration error.
      c.focal_px = focal_of(c) * (1.0 + 0.01 * id);
      c.height_m *= 1.0 + 0.01 * id;  // the same footprint with the longer focal length
      c.distortion[0] += 0.01 * id;
      c.calibration_error_m = (id % 2 ? -1.0 : 1.0) * sc.camera.calibration_error_m;
      out.push_back(c);
    }
  return out;
}

struct RenderedCamera::Impl {
  int id = 0;
  vision::CameraModel camera;
  vision::FloorFrame floor;        // where the camera is: what the renderer draws from
  vision::FloorFrame calibration;  // where its floor calibration says it is: what the pipeline maps with
  vision::VisionConfig config;
  std::unique_ptr<vision::Renderer> renderer;
  std::unique_ptr<vision::Pipeline> pipeline;
  vision::RenderOptions options;
  std::vector<vision::RenderedObstacle> obstacles;
  vision::FrameResult last;
  std::uint64_t frames = 0;
  double render_s = 0.0;
  std::string placement;
  std::string camera_keys;  // [camera] id and border_fade_px
  std::string body;         // every table after [camera]

  // The vision config's text; `more_camera_keys`: the [camera] keys a swarm-vision process needs besides
  // (files, source) and any table before the body ([bus]).
  std::string toml(const std::string& more_camera_keys, const std::string& bus = "") const {
    return "[camera]\n" + camera_keys + more_camera_keys + bus + body;
  }
};

RenderedCamera::RenderedCamera(const Scenario& sc) : RenderedCamera(sc, render_cameras(sc).at(0), render_cameras(sc)) {}

RenderedCamera::RenderedCamera(const Scenario& sc, const SimCamera& cam, const std::vector<SimCamera>& all)
    : impl_(std::make_unique<Impl>()) {
  const bool aruco = sc.robots.size() > std::size(kPairs);
  if (sc.robots.size() > kMaxArucoRobots)
    throw std::runtime_error("--render draws tags for at most " + std::to_string(kMaxArucoRobots) +
                             " robots; this scenario has " + std::to_string(sc.robots.size()));
  impl_->id = cam.id;
  auto& c = impl_->camera;
  const double f = focal_of(cam);
  c.camera_matrix = cv::Matx33d(f, 0.0, cam.cx_px.value_or(0.5 * cam.width_px), 0.0, f * 0.998,
                                cam.cy_px.value_or(0.5 * cam.height_px), 0.0, 0.0, 1.0);
  c.distortion = cam.distortion;
  c.image_size = {cam.width_px, cam.height_px};
  impl_->floor = vision::FloorFrame::looking_down(cam.x_m, cam.y_m, cam.height_m, cam.tilt_x_rad, cam.tilt_y_rad);
  impl_->calibration = vision::FloorFrame::looking_down(cam.x_m + cam.calibration_error_m, cam.y_m, cam.height_m,
                                                        cam.tilt_x_rad, cam.tilt_y_rad);

  // One set of tags for every camera, sized for the coarsest: colour tags at least 15 pixels across (5 cm at
  // 2.5 m), ArUco markers at least 28 (4 pixels per cell of a 4x4 marker with its border and margin).
  double coarsest = 0.0;
  for (const auto& other : all) coarsest = std::max(coarsest, m_per_px(other));
  const double tag_m = std::max(0.05, 15.0 * coarsest);
  const double marker_m = std::max(0.06, 28.0 * coarsest);
  char buf[256];
  std::snprintf(buf, sizeof buf, "camera %d %.2f m above (%.2f, %.2f), %dx%d, %.1f mm per pixel, %s %.1f cm", cam.id,
                cam.height_m, cam.x_m, cam.y_m, cam.width_px, cam.height_px, 1000.0 * m_per_px(cam),
                aruco ? "markers" : "tags", 100.0 * (aruco ? marker_m : tag_m));
  impl_->placement = buf;

  // A strip of overlap_m between neighbours: the border fade spans half of it, in this camera's pixels.
  const double fade_px = sc.camera.border_fade_px > 0.0
                             ? sc.camera.border_fade_px
                             : (all.size() > 1 ? 0.5 * sc.camera.overlap_m / m_per_px(cam) : 0.0);
  // The vision config but its [camera] table's files and source (and [bus]): what the in-process pipeline
  // parses and what write_vision_config writes for a swarm-vision process, one text.
  impl_->camera_keys = "id = " + std::to_string(cam.id) + "\nborder_fade_px = " + std::to_string(fade_px) + "\n";
  std::string text = "[tags]\n";
  if (aruco)
    text += "kind = \"aruco\"\naruco_size_m = " + std::to_string(marker_m) + "\nheight_m = 0.10\n";
  else
    text += "diameter_m = " + std::to_string(tag_m) + "\nspacing_m = " + std::to_string(1.4 * tag_m) +
            "\nheight_m = 0.10\n";
  for (std::size_t i = 0; i < sc.robots.size(); ++i) {
    text += "[[robots]]\nid = " + std::to_string(sc.robots[i].id) + "\n";
    if (aruco)
      text += "aruco_id = " + std::to_string(i) + "\n";
    else
      text += "front = \"" + std::string(kPairs[i][0]) + "\"\nback = \"" + kPairs[i][1] + "\"\n";
  }
  text += "[obstacles]\ncolor = \"green\"\n";
  if (aruco) text += "[body]\nradius_m = " + std::to_string(std::max(0.08, 0.75 * marker_m)) + "\n";
  impl_->body = text;
  auto cfg = vision::parse_vision_config(impl_->toml(""), "swarm-sim --render");
  if (!cfg) throw std::runtime_error(cfg.error().message);
  impl_->config = cfg.value();
  impl_->options = vision::RenderOptions::from_config(impl_->config);
  impl_->options.blur_sigma_px = 0.8;
  impl_->options.noise_sigma = 2.0;
  impl_->options.supersampling = 1;  // real time: one ray per pixel
  impl_->options.seed = sc.seed + static_cast<std::uint64_t>(cam.id);
  for (const auto& o : sc.obstacles) impl_->obstacles.push_back({o.center.x(), o.center.y(), o.radius_m});
  impl_->renderer = std::make_unique<vision::Renderer>(impl_->camera, impl_->floor);
}

RenderedCamera::~RenderedCamera() = default;

cv::Mat RenderedCamera::render(const bus::Poses& truth) {
  std::vector<vision::RenderedRobot> robots;
  for (const auto& r : truth.robots) robots.push_back({r.id, r.x_m, r.y_m, r.heading_rad, true, true});
  const auto t0 = std::chrono::steady_clock::now();
  cv::Mat frame = impl_->renderer->render(robots, impl_->obstacles, impl_->options);
  impl_->render_s = seconds_since(t0);
  ++impl_->frames;  // each camera counts its own frames
  return frame;
}

bus::Poses RenderedCamera::capture(const bus::Poses& truth) {
  const cv::Mat frame = render(truth);
  // Built on first use: with --frames-bind the pipelines run in the swarm-vision processes instead.
  if (!impl_->pipeline)
    impl_->pipeline = std::make_unique<vision::Pipeline>(impl_->camera, impl_->calibration, impl_->config);
  impl_->last = impl_->pipeline->process(frame, truth.capture_time_s);
  impl_->last.frame_seq = impl_->frames;
  return impl_->last.poses_message();
}

std::uint64_t RenderedCamera::frames() const { return impl_->frames; }

jetswarm::Result<std::string> RenderedCamera::write_vision_config(const std::string& dir, const std::string& source,
                                                                  const std::string& frontend) const {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return jetswarm::Result<std::string>::failure("--camera-configs " + dir + ": " + ec.message());
  const std::string id = std::to_string(impl_->id);
  const fs::path intrinsics = fs::path(dir) / ("camera_" + id + ".yml");
  const fs::path floor = fs::path(dir) / ("floor_" + id + ".yml");
  const fs::path config = fs::path(dir) / ("camera_" + id + ".toml");
  if (auto r = vision::save_camera_model(impl_->camera, intrinsics.string()); !r)
    return jetswarm::Result<std::string>::failure(r.error().message);
  if (auto r = vision::save_floor_frame(impl_->calibration, floor.string()); !r)
    return jetswarm::Result<std::string>::failure(r.error().message);
  // TOML basic strings: an endpoint has no quote or backslash, a file name here neither.
  const std::string text =
      "# swarm-vision config for rendered camera " + id + " (" + impl_->placement +
      "), written by swarm-sim world: the config its in-process pipeline would run\n" +
      impl_->toml("source = \"" + source + "\"\ncalibration = \"" + intrinsics.filename().string() + "\"\nfloor = \"" +
                      floor.filename().string() + "\"\n",
                  "[bus]\nfrontend = \"" + frontend + "\"\n");
  std::ofstream out(config);
  out << text;
  if (!out.flush()) return jetswarm::Result<std::string>::failure("cannot write " + config.string());
  return jetswarm::Result<std::string>(config.string());
}

bus::Obstacles RenderedCamera::obstacles() const { return impl_->last.obstacles_message(); }
bool RenderedCamera::obstacles_changed() const { return impl_->last.obstacles_changed; }
double RenderedCamera::last_process_time_s() const { return impl_->last.process_time_s; }
double RenderedCamera::last_render_time_s() const { return impl_->render_s; }
std::string RenderedCamera::describe() const { return impl_->placement; }
int RenderedCamera::id() const { return impl_->id; }

}  // namespace jetswarm::sim

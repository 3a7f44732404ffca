// swarm-vision-bench: times the per-frame pipeline on rendered frames (scripts/bench-vision runs it
// beside the paper-style Python pipeline, tests/vision/paper_pipeline.py, on the same frames).
//   --write DIR    render the scenes (640x480, 1280x720, 1920x1080; 3 robots, 2 obstacles) as PNGs + scene.json
//   --measure DIR  time steady tracking, whole-frame acquisition (robots), the whole job every frame
//                  (robots and obstacles) and capture-to-publish latency
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/command_line.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/vision/capture.hpp"
#include "jetswarm/vision/pipeline.hpp"
#include "jetswarm/vision/render.hpp"
// The tests' camera, floor and robots: the benchmark times the scene the tests check.
#include "scene.hpp"  // tests/vision: the scene the vision tests render, so the benchmark measures the same frames

using namespace jetswarm;
using namespace jetswarm::vision;
namespace fs = std::filesystem;
namespace scene = jetswarm::vision::test;

namespace {

struct Scene {
  std::string name;
  CameraModel camera;
  FloorFrame floor = scene::floor_frame();
};

std::vector<Scene> scenes() {
  Scene hd;
  hd.name = "1280x720";
  hd.camera = scene::camera_720p();
  Scene vga;
  vga.name = "640x480";
  vga.camera.camera_matrix = cv::Matx33d(420.0, 0, 320.4, 0, 419.2, 239.6, 0, 0, 1);
  vga.camera.distortion = hd.camera.distortion;
  vga.camera.image_size = {640, 480};
  Scene fhd;
  fhd.name = "1920x1080";
  fhd.camera = hd.camera.scaled_to({1920, 1080});
  return {vga, hd, fhd};
}

// Robot 1 on a circle at 0.3 m/s, robot 2 on a line at 0.2 m/s, robot 3 turning on the spot.
std::vector<RenderedRobot> robots_at(double t) {
  return {{1, 1.25 + 0.5 * std::cos(0.6 * t), 1.0 + 0.5 * std::sin(0.6 * t), 0.6 * t + kPi / 2},
          {2, 0.3 + 0.2 * t, 0.4, 0.0},
          {3, 2.0, 1.6, 1.5 * t}};
}
const std::vector<RenderedObstacle> kObstacles = {{0.6, 1.5, 0.10}, {1.9, 0.8, 0.15}};

void write_colour(std::ofstream& j, const TagColor& c) {
  j << "{\"name\": \"" << c.name << "\", \"hue\": [" << c.hsv.hue_min << ", " << c.hsv.hue_max << "], \"sat\": ["
    << c.hsv.sat_min << ", " << c.hsv.sat_max << "], \"val\": [" << c.hsv.val_min << ", " << c.hsv.val_max << "]}";
}

int write(const std::string& dir, int frames) {
  const auto cfg = scene::config();
  RenderOptions o = RenderOptions::from_config(cfg);
  o.noise_sigma = 3.0;
  o.blur_sigma_px = 0.8;
  for (const auto& s : scenes()) {
    const fs::path d = fs::path(dir) / s.name;
    fs::create_directories(d);
    const Renderer renderer(s.camera, s.floor);
    for (int i = 0; i < frames; ++i) {
      o.seed = static_cast<std::uint64_t>(i + 1);
      char name[32];
      std::snprintf(name, sizeof name, "%05d.png", i);
      cv::imwrite((d / name).string(), renderer.render(robots_at(i / 30.0), kObstacles, o));
      if ((i + 1) % 50 == 0) std::fprintf(stderr, "  %s: %d/%d frames rendered\n", s.name.c_str(), i + 1, frames);
    }
    // What the Python pipeline needs to do the same job: camera, floor, colours, robots.
    std::ofstream j(d / "scene.json");
    const auto& k = s.camera.camera_matrix;
    j << "{\"camera_matrix\": [[" << k(0, 0) << ", 0, " << k(0, 2) << "], [0, " << k(1, 1) << ", " << k(1, 2)
      << "], [0, 0, 1]],\n \"distortion\": [";
    for (std::size_t i = 0; i < s.camera.distortion.size(); ++i) j << (i ? ", " : "") << s.camera.distortion[i];
    const auto& r = s.floor.rvec_floor_to_camera;
    const auto& t = s.floor.tvec_floor_to_camera_m;
    j << "],\n \"rvec\": [" << r[0] << ", " << r[1] << ", " << r[2] << "], \"tvec\": [" << t[0] << ", " << t[1] << ", "
      << t[2] << "],\n \"obstacle_height_m\": " << cfg.obstacles.height_m << ", \"tag_height_m\": " << cfg.tags.height_m
      << ", \"tag_spacing_m\": " << cfg.tags.spacing_m << ",\n \"colors\": [";
    bool first = true;
    for (const auto& [name, c] : cfg.colors) {
      j << (first ? "" : ", ");
      write_colour(j, c);
      first = false;
    }
    j << "],\n \"robots\": [";
    for (std::size_t i = 0; i < cfg.robots.size(); ++i)
      j << (i ? ", " : "") << "{\"id\": " << cfg.robots[i].id << ", \"front\": \"" << cfg.robots[i].front
        << "\", \"back\": \"" << cfg.robots[i].back << "\"}";
    j << "],\n \"obstacle_color\": \"" << cfg.obstacles.color << "\"}\n";
  }
  return 0;
}

struct Timing {
  double p50_ms = 0;
  double p99_ms = 0;
};
Timing timing(std::vector<double> s) {
  std::sort(s.begin(), s.end());
  const auto at = [&](double q) { return 1e3 * s[static_cast<std::size_t>(q * static_cast<double>(s.size() - 1))]; };
  return {at(0.5), at(0.99)};
}

// Frames from memory (no decoding in the capture thread), paced at 30 fps by the capture thread.
class MemorySource final : public FrameSource {
 public:
  explicit MemorySource(const std::vector<cv::Mat>& frames) : frames_(frames) {}
  Result<> open() override { return {}; }
  bool read(cv::Mat& frame) override {
    if (next_ >= frames_.size()) return false;
    frame = frames_[next_++];
    return true;
  }
  void close() override {}
  // A file-like source: the capture thread paces it and stops at its end.
  SourceKind kind() const override { return SourceKind::video_file; }
  std::string describe() const override { return "memory"; }

 private:
  const std::vector<cv::Mat>& frames_;
  std::size_t next_ = 0;
};

int measure(const std::string& dir) {
  cv::setNumThreads(1);  // one core: the figure the issue asks for, and the same for the Python side
  const auto cfg = scene::config();
  std::printf("{");
  bool first_scene = true;
  for (const auto& s : scenes()) {
    const fs::path d = fs::path(dir) / s.name;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d))
      if (e.path().extension() == ".png") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    std::vector<cv::Mat> frames;
    for (const auto& f : files) frames.push_back(cv::imread(f.string(), cv::IMREAD_COLOR));
    if (frames.empty()) {
      std::fprintf(stderr, "swarm-vision-bench: %s: no frames (run --write first)\n", d.c_str());
      return 2;
    }
    // Steady tracking: the pipeline as swarm-vision runs it (first frames acquire, then windows).
    std::vector<double> track_s;
    std::size_t lost = 0;
    {
      Pipeline p(s.camera, s.floor, cfg);
      for (std::size_t i = 0; i < frames.size(); ++i) {
        const auto r = p.process(frames[i], static_cast<double>(i) / 30.0);
        if (i >= 5) track_s.push_back(r.process_time_s);
        for (const auto& rp : r.poses) lost += rp.lost ? 1 : 0;
      }
    }
    // Whole-frame acquisition of the robots every frame (obstacles once, on the first frame).
    std::vector<double> acq_s;
    {
      Pipeline p(s.camera, s.floor, scene::config("period_frames = 100000\n"));
      p.set_always_full_frame(true);
      for (std::size_t i = 0; i < frames.size(); ++i) {
        const double t = p.process(frames[i], static_cast<double>(i) / 30.0).process_time_s;
        if (i > 0) acq_s.push_back(t);
      }
    }
    // The whole job every frame, as the Python pipelines do it: robots and obstacles.
    std::vector<double> full_s;
    {
      Pipeline p(s.camera, s.floor, scene::config("period_frames = 1\n"));
      p.set_always_full_frame(true);
      for (std::size_t i = 0; i < frames.size(); ++i)
        full_s.push_back(p.process(frames[i], static_cast<double>(i) / 30.0).process_time_s);
    }
    // Capture-to-publish: capture thread -> pipeline -> FlatBuffers encode -> ZeroMQ send, with a
    // subscriber connected so that every message is really sent.
    std::vector<double> latency_s;
    {
      zmq::context_t ctx(1);
      bus::Publisher pub(ctx, "tcp://127.0.0.1:*", bus::SocketOptions::bound());
      bus::Subscriber sub(ctx, pub.endpoint());
      sub.subscribe(bus::kPosesTopic);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      CaptureOptions copt;
      copt.replay_fps = 30.0;
      CaptureThread cap(std::make_unique<MemorySource>(frames), copt);
      Pipeline p(s.camera, s.floor, cfg);
      std::size_t n = 0;
      for (;;) {
        auto f = cap.next(0.5);
        if (!f) {
          if (cap.finished()) break;
          continue;
        }
        const auto r = p.process(f->bgr, f->capture_time_s);
        pub.publish(r.poses_message());
        if (r.obstacles_changed) pub.publish(r.obstacles_message());
        if (++n > 5) latency_s.push_back(monotonic_s() - f->capture_time_s);
        (void)sub.poll_latest(std::chrono::milliseconds(0));
      }
    }
    const auto t = timing(track_s);
    const auto f = timing(full_s);
    const auto a = timing(acq_s);
    const auto l = timing(latency_s);
    std::printf(
        "%s\"%s\": {\"frames\": %zu, \"lost_robot_frames\": %zu, \"tracking_p50_ms\": %.4f, \"tracking_p99_ms\": %.4f, "
        "\"acquisition_p50_ms\": %.4f, \"acquisition_p99_ms\": %.4f, \"full_job_p50_ms\": %.4f, \"full_job_p99_ms\": "
        "%.4f, \"latency_p50_ms\": %.4f, \"latency_p99_ms\": %.4f}",
        first_scene ? "" : ", ", s.name.c_str(), frames.size(), lost, t.p50_ms, t.p99_ms, a.p50_ms, a.p99_ms, f.p50_ms,
        f.p99_ms, l.p50_ms, l.p99_ms);
    first_scene = false;
  }
  std::printf("}\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "swarm-vision-bench: per-frame pipeline timings on rendered frames (run it through scripts/bench-vision)"};
  std::string write_dir;
  std::string measure_dir;
  int frames = 300;
  app.add_option("--write", write_dir, "render the benchmark scenes into this folder");
  app.add_option("--frames", frames, "frames per scene (with --write)")->capture_default_str();
  app.add_option("--measure", measure_dir, "time the pipeline on the frames in this folder; prints JSON");
  if (const auto done = jetswarm::parse_command_line(app, argc, argv)) return *done;
  setup_logging("swarm-vision-bench", "warn");
  if (!write_dir.empty()) return write(write_dir, frames);
  if (!measure_dir.empty()) return measure(measure_dir);
  std::fprintf(stderr, "swarm-vision-bench: give --write DIR or --measure DIR (see --help)\n");
  return 2;
}

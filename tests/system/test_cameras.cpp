// Several cameras, one floor frame (issue 16, "Must show"): a robot drives back and forth across the strip two
// rendered cameras share; the pose every reader fuses from their frames (bus/fusion.hpp) is scored against
// sim/truth. Fewer crossings here than scripts/bench-cameras (JETSWARM_CROSSINGS, default 2: under 60 s).
// The topology is the real one: the world renders and streams each camera's frames (--frames-bind), and one
// swarm-vision process per camera, configured by the world (--camera-configs), publishes that camera's poses.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "jetswarm/bus/fusion.hpp"
#include "system.hpp"

using namespace jetswarm;
using namespace jetswarm::test;

namespace {

const std::string kCameras = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/cams_two_crossing.toml";

struct Stamped {
  double t_s;
  double x_m;
  double y_m;
};

[[maybe_unused]] double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

#ifdef JETSWARM_WITH_RENDER
TEST_CASE("two rendered cameras: the fused pose crosses their overlap without a jump, a gap or a second pose") {
  const int crossings = std::getenv("JETSWARM_CROSSINGS") ? std::atoi(std::getenv("JETSWARM_CROSSINGS")) : 2;
  const sim::Scenario sc = sim::load_scenario(kCameras);
  const double x0 = 0.6, x1 = 2.4, strip_centre = 0.5 * (x0 + x1), half_strip = 0.5 * sc.camera.overlap_m;
  System sys({"--render"}, kCameras, {1}, 1, /*vision_processes=*/true);
  REQUIRE(sys.vision_processes() == 2);
  sys.observe(bus::kPosesTopic);
  REQUIRE(sys.ctl({"formation", "column", "--leader", "1", "--spacing", "0.3"}));
  std::vector<std::string> path = {"path"};
  for (int k = 0; k < crossings; ++k) path.push_back(k % 2 == 0 ? "2.4,1.0" : "0.6,1.0");
  path.insert(path.end(), {"--speed", "0.15"});
  REQUIRE(sys.ctl(path));
  REQUIRE(sys.ctl({"resume"}));
  const double leg_s = (x1 - x0) / 0.15;
  sys.pump(crossings * (leg_s + 2.0) + 3.0);  // a leg, its turn, and the start
  // Each swarm-vision's summary line (frames, latency from capture to publish, ...) when stopped.
  for (std::size_t i = 0; i < sys.vision_processes(); ++i) {
    kill(sys.vision(i).pid(), SIGTERM);
    CHECK(sys.vision(i).wait_exit(10s) == 0);
    while (const auto line = sys.vision(i).read_line(1s))
      if (line->starts_with("frames ")) std::printf("VISION|camera %zu|%s\n", i, line->c_str());
    // Its last 5-s report: the frames its stream dropped (late, skipped for a newer one) and its reopens.
    const std::string log = sys.vision(i).stderr_text();
    if (const auto at = log.rfind(" dropped frames"); at != std::string::npos) {
      const auto from = log.rfind("full searches, ", at);
      const auto to = log.find('\n', at);
      if (from != std::string::npos)
        std::printf("VISION|camera %zu|%s\n", i, log.substr(from + 15, to - from - 15).c_str());
    }
  }

  // The truth, and the fused pose of robot 1 from every camera frame in arrival order.
  std::vector<Stamped> truth;
  std::vector<bus::FusedPose> fused;
  std::vector<double> fused_frame_s;  // the stamp of the frame that gave each fused pose
  bus::FrameFusion fusion;
  int frames = 0, most_per_frame = 0, fused_from_two = 0;
  for (const auto& r : sys.records()) {
    const bus::Bytes bytes(r.payload.data(), r.payload.size());
    if (r.topic == sim::kTruthTopic) {
      if (auto t = bus::decode<bus::Poses>(bytes); t && !t.value().robots.empty())
        truth.push_back({t.value().capture_time_s, t.value().robots[0].x_m, t.value().robots[0].y_m});
    } else if (r.topic == bus::kPosesTopic) {
      auto p = bus::decode<bus::Poses>(bytes);
      REQUIRE(p);
      ++frames;
      int of_robot = 0;
      for (const auto& f : fusion.take(p.value()))
        if (f.pose.id == 1 && !f.pose.lost) {
          ++of_robot;
          fused.push_back(f);
          fused_frame_s.push_back(p.value().capture_time_s);
          if (f.cameras == 2) ++fused_from_two;
        }
      most_per_frame = std::max(most_per_frame, of_robot);
    }
  }
  REQUIRE(truth.size() > 100);
  REQUIRE(fused.size() > 100);
  // Poses come from the swarm-vision processes only: at most one frame of poses per rendered frame (the world
  // publishing its own as well would double them).
  CHECK(static_cast<std::size_t>(frames) <= truth.size());
  std::sort(truth.begin(), truth.end(), [](const Stamped& a, const Stamped& b) { return a.t_s < b.t_s; });
  // Where the robot truly was at a stamp (truth frames come at the cameras' combined rate: linear in between).
  const auto truth_at = [&](double t) -> std::optional<Stamped> {
    const auto it =
        std::lower_bound(truth.begin(), truth.end(), t, [](const Stamped& s, double v) { return s.t_s < v; });
    if (it == truth.begin() || it == truth.end()) return std::nullopt;
    const auto& a = *(it - 1);
    const auto& b = *it;
    const double k = (t - a.t_s) / std::max(b.t_s - a.t_s, 1e-9);
    return Stamped{t, a.x_m + k * (b.x_m - a.x_m), a.y_m + k * (b.y_m - a.y_m)};
  };
  int crossed = 0;
  for (std::size_t i = 1; i < truth.size(); ++i)
    if ((truth[i - 1].x_m - strip_centre) * (truth[i].x_m - strip_centre) < 0.0) ++crossed;
  // The error's step from one fused pose to the next: in the strip (where the cameras blend) and outside
  // (one camera: the noise the jump is judged beyond). A switch between the two calibrations would step by
  // their difference (4 mm here) plus the noise.
  std::vector<double> steps_in, steps_out;
  double worst_gap_s = 0.0, worst_error_m = 0.0;
  std::size_t worst_frames_between = 0;  // camera frames published between two fused poses, at most
  std::optional<Vec2> last_error;
  double last_frame_s = 0.0;
  for (std::size_t i = 0; i < fused.size(); ++i) {
    const auto& f = fused[i];
    const auto t = truth_at(f.capture_time_s);
    if (!t) continue;
    const Vec2 e(f.pose.x_m - t->x_m, f.pose.y_m - t->y_m);
    worst_error_m = std::max(worst_error_m, e.norm());
    if (last_error) {
      const double step = (e - *last_error).norm();
      (std::abs(t->x_m - strip_centre) < half_strip ? steps_in : steps_out).push_back(step);
      worst_gap_s = std::max(worst_gap_s, fused_frame_s[i] - last_frame_s);
      // Every frame the world published has its truth frame with the same stamp: count those in between.
      const auto lo = std::upper_bound(truth.begin(), truth.end(), last_frame_s + 1e-6,
                                       [](double v, const Stamped& s) { return v < s.t_s; });
      const auto hi = std::lower_bound(truth.begin(), truth.end(), fused_frame_s[i] - 1e-6,
                                       [](const Stamped& s, double v) { return s.t_s < v; });
      worst_frames_between =
          std::max(worst_frames_between, static_cast<std::size_t>(std::max<std::ptrdiff_t>(hi - lo, 0)));
    }
    last_error = e;
    last_frame_s = fused_frame_s[i];
  }
  REQUIRE_FALSE(steps_in.empty());
  REQUIRE_FALSE(steps_out.empty());
  const double jump_in = *std::max_element(steps_in.begin(), steps_in.end());
  const double noise_out = *std::max_element(steps_out.begin(), steps_out.end());
  const double period_s = 1.0 / sc.camera.rate_hz;
  std::printf(
      "CAMERAS|crossings %d|frames %d|fused %zu (%d from two cameras)|max poses per frame %d|"
      "max step in strip %.2f mm (p50 %.2f)|outside %.2f mm (p50 %.2f)|max gap %.1f ms (frame %.1f ms)|"
      "max frames between two poses %zu|max error %.1f mm\n",
      crossed, frames, fused.size(), fused_from_two, most_per_frame, 1e3 * jump_in, 1e3 * percentile(steps_in, 0.5),
      1e3 * noise_out, 1e3 * percentile(steps_out, 0.5), 1e3 * worst_gap_s, 1e3 * period_s, worst_frames_between,
      1e3 * worst_error_m);
  CHECK(crossed >= crossings);
  CHECK(fused_from_two > 0);   // the strip was seen by both cameras ...
  CHECK(most_per_frame == 1);  // ... and gave one pose
  CHECK(jump_in <= noise_out + 0.005);
  // No gap over one frame: outside the strip every other frame is the other camera's, which does not see the
  // robot (one frame between two poses); more would be a frame whose camera saw the robot and gave no pose.
  // Frames the loaded host never rendered (the world skips them, as a camera drops frames) are not counted:
  // they show in the time gap printed above, not here.
  CHECK(worst_frames_between <= 1);
}
#endif

#ifdef JETSWARM_WITH_RENDER
namespace {

struct FormationRun {
  sim::Metrics metrics;
  std::size_t samples = 0;
};

// scenarios/cams_four_ten.toml with [camera] count = `count`, through the real processes until the goal.
FormationRun formation_run(int count, const fs::path& dir) {
  std::ifstream in(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/cams_four_ten.toml");
  std::stringstream text;
  text << in.rdbuf();
  std::string toml = text.str();
  const std::string key = "count = 4";
  REQUIRE(toml.find(key) != std::string::npos);
  toml.replace(toml.find(key), key.size(), "count = " + std::to_string(count));
  const auto path = (dir / ("cams_" + std::to_string(count) + ".toml")).string();
  std::ofstream(path) << toml;
  const sim::Scenario sc = sim::load_scenario(path);
  std::vector<int> ids;
  for (const auto& r : sc.robots) ids.push_back(r.id);
  System sys({"--render"}, path, ids, 1, /*vision_processes=*/true);
  REQUIRE(sys.vision_processes() == static_cast<std::size_t>(count));
  REQUIRE(sys.ctl({"formation", "--scenario", path}));
  REQUIRE(sys.ctl({"goal", "--scenario", path}));
  REQUIRE(sys.ctl({"resume"}));
  for (int i = 0; i < 60; ++i) {  // the leader needs about 20 s for its 2 m; at most 60 s
    sys.pump(1.0);
    if (i > 15 && sys.state(1) && sys.state(1)->mode == bus::Mode::goal_reached) break;
  }
  sys.pump(3.0);
  FormationRun run;
  const auto samples = sim::samples_from_bus(sc, sys.records());
  run.samples = samples.size();
  run.metrics = sim::compute_metrics(sc, samples);
  return run;
}

}  // namespace

// Minutes of 11 processes rendering and detecting: scripts/bench-cameras runs it (--no-skip), ctest does not.
TEST_CASE("four rendered cameras and 10 robots: the formation error within 20 % of one camera's" * doctest::skip()) {
  const fs::path dir = fs::temp_directory_path() / ("jetswarm-cams-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const FormationRun four = formation_run(4, dir);
  const FormationRun one = formation_run(1, dir);
  fs::remove_all(dir);
  for (const auto* r : {&four, &one}) {
    REQUIRE(r->metrics.formation_rms_error_m.has_value());
    std::printf("FORMATION|%s|goal %s|samples %zu|formation rms %.1f mm|max %.1f mm|moving rms %.1f mm\n",
                r == &four ? "4 cameras 640x480" : "1 camera 1280x720",
                r->metrics.goal_reached ? "reached" : "NOT reached", r->samples,
                1e3 * *r->metrics.formation_rms_error_m, 1e3 * r->metrics.formation_max_error_m.value_or(0.0),
                1e3 * r->metrics.formation_rms_moving_error_m.value_or(0.0));
  }
  const double ratio = *four.metrics.formation_rms_error_m / *one.metrics.formation_rms_error_m;
  std::printf("FORMATION|ratio 4 cameras / 1 camera|%.2f\n", ratio);
  CHECK(four.metrics.goal_reached);
  CHECK(one.metrics.goal_reached);
  CHECK(ratio <= 1.2);
}
#endif

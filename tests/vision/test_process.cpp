// swarm-vision as a process: a real swarm-broker, rendered frames replayed from a folder, and the
// test subscribing to what comes out.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/process.hpp"
#include "jetswarm/vision/render.hpp"
#include "scene.hpp"

using namespace std::chrono_literals;
using namespace jetswarm;
using namespace jetswarm::vision;
namespace scene = jetswarm::vision::test;
using jetswarm::test::Process;

namespace {

std::filesystem::path fresh_dir(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("jetswarm-vision-proc-" + std::to_string(::getpid())) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Nine photos of a 10x7 chessboard of 0.03 m squares (9x6 inner corners) by the `truth` camera, from a 3x3
// grid of tilted poses 0.6 m away, written as view1.png ... view9.png into `folder`; their paths.
std::vector<std::string> write_chessboard_views(const std::filesystem::path& folder, const CameraModel& truth) {
  const Renderer renderer(truth, scene::floor_frame());
  RenderOptions o;
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.6;
  o.supersampling = 2;
  std::vector<std::string> paths;
  for (const double gx : {-1.0, 0.0, 1.0})
    for (const double gy : {-1.0, 0.0, 1.0}) {
      const double z = 0.6;
      const cv::Vec3d rvec(0.4 * (gy == 0.0 ? 1.0 : gy), 0.4 * (gx == 0.0 ? -1.0 : -gx), 0.1 * gx);
      cv::Matx33d r;
      cv::Rodrigues(rvec, r);
      const cv::Vec3d tvec = cv::Vec3d(gx * 0.36 * z, gy * 0.23 * z, z) - r * cv::Vec3d(0.12, 0.075, 0.0);
      o.seed = static_cast<std::uint64_t>(paths.size() + 1);
      paths.push_back((folder / ("view" + std::to_string(paths.size() + 1) + ".png")).string());
      cv::imwrite(paths.back(), renderer.render_chessboard(10, 7, 0.03, rvec, tvec, o));
    }
  return paths;
}

// A config folder: vision.toml, camera.yml, floor.yml and an empty frames/.
std::filesystem::path make_config_dir(const std::string& name, const std::string& extra_config = "") {
  const auto dir = fresh_dir(name);
  REQUIRE(save_camera_model(scene::camera_720p(), (dir / "camera.yml").string()));
  REQUIRE(save_floor_frame(scene::floor_frame(), (dir / "floor.yml").string()));
  std::ofstream(dir / "vision.toml") << "[camera]\nsource = \"frames\"\ncalibration = \"camera.yml\"\nfloor = "
                                        "\"floor.yml\"\n"
                                     << "fps = 30\n"
                                     << scene::kConfigText << extra_config;
  std::filesystem::create_directories(dir / "frames");
  return dir;
}

// Robot 1 driving along x at 0.3 m/s (30 fps) at frame i, one obstacle.
cv::Mat frame_of_robot(const Renderer& renderer, RenderOptions& o, int i) {
  const std::vector<RenderedObstacle> obstacles = {{1.8, 1.5, 0.12}};
  const std::vector<RenderedRobot> robots = {{1, 0.5 + 0.01 * i, 0.8, 0.0}};
  o.seed = static_cast<std::uint64_t>(i + 1);
  return renderer.render(robots, obstacles, o);
}

void write_frame(const std::filesystem::path& dir, int i, const cv::Mat& image) {
  char name[32];
  std::snprintf(name, sizeof name, "%05d.png", i);
  REQUIRE(cv::imwrite((dir / "frames" / name).string(), image));
}

RenderOptions noisy_options() {
  RenderOptions o = RenderOptions::from_config(scene::config());
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.8;
  return o;
}

// make_config_dir with `count` rendered frames of frame_of_robot.
std::filesystem::path make_run(int count) {
  const auto dir = make_config_dir("run");
  const Renderer renderer(scene::camera_720p(), scene::floor_frame());
  RenderOptions o = noisy_options();
  for (int i = 0; i < count; ++i) write_frame(dir, i, frame_of_robot(renderer, o, i));
  return dir;
}

// "frames 45 full_searches 1 ..." -> the number after `key`, or -1.
long summary_value(const std::string& line, const std::string& key) {
  const auto at = line.find(key + " ");
  if (at == std::string::npos) return -1;
  return std::stol(line.substr(at + key.size() + 1));
}

// Sets (or, with nullptr, removes) an environment variable for the processes a test starts; restores it.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    value ? setenv(name, value, 1) : unsetenv(name);
  }
  ~ScopedEnv() { old_ ? setenv(name_, old_->c_str(), 1) : unsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

}  // namespace

TEST_CASE("swarm-vision publishes every frame's poses and the latched obstacles through swarm-broker") {
  const int count = 45;
  const auto dir = make_run(count);
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, broker.backend);
  sub.subscribe(bus::kPosesTopic);
  sub.subscribe(bus::kObstaclesTopic);
  std::this_thread::sleep_for(200ms);  // the subscription reaches the broker before frames flow

  Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--frontend", broker.frontend,
                  "--log-level", "warn"});
  std::vector<bus::Poses> poses;
  std::optional<bus::Obstacles> obstacles;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline && vision.running()) {
    if (auto m = sub.receive(200ms)) {
      if (const auto* p = std::get_if<bus::Poses>(&m->message)) poses.push_back(*p);
      if (const auto* ob = std::get_if<bus::Obstacles>(&m->message)) obstacles = *ob;
    }
    if (vision.wait_exit(0ms)) break;
  }
  while (auto m = sub.receive(300ms))
    if (const auto* p = std::get_if<bus::Poses>(&m->message)) poses.push_back(*p);
  REQUIRE(vision.wait_exit(5s) == 0);
  const auto summary = vision.read_line(1s);
  REQUIRE(summary);
  MESSAGE(*summary);
  CHECK(summary->starts_with("frames 45 "));
  CHECK(summary_value(*summary, "latency_p50_ms") >= 0);  // a number: capture stamps on this host's clock

  // A late connection may lose the first frames (ZeroMQ's slow joiner), never later ones.
  REQUIRE(poses.size() >= count - 5);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    CHECK(poses[i].frame_seq == poses[i - 1].frame_seq + 1);
    CHECK(poses[i].capture_time_s > poses[i - 1].capture_time_s);
  }
  const double now_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  CHECK(poses.back().capture_time_s < now_s);  // the same host's monotonic clock
  CHECK(poses.back().capture_time_s > now_s - 30.0);
  for (const auto& p : poses) {
    REQUIRE(p.robots.size() == 3);
    const auto& r1 = p.robots[0];
    CHECK(r1.id == 1);
    CHECK_FALSE(r1.lost);
    const double truth_x = 0.5 + 0.01 * static_cast<double>(p.frame_seq - 1);
    CHECK(std::abs(r1.x_m - truth_x) < 0.005);
    CHECK(std::abs(r1.y_m - 0.8) < 0.005);
    CHECK(p.robots[1].lost);  // robots 2 and 3 are configured but absent: flagged
    CHECK(p.robots[2].lost);
  }
  REQUIRE(obstacles);
  REQUIRE(obstacles->circles.size() == 1);
  CHECK(std::hypot(obstacles->circles[0].x_m - 1.8, obstacles->circles[0].y_m - 1.5) < 0.01);
}

TEST_CASE("a frame size that changes mid-stream is refused frame by frame, never a crash") {
  // 8 frames at the calibration's 1280x720, 4 at 1000x700 (another aspect ratio: refused), 4 at
  // 640x360 (the same aspect ratio: scaled), 8 more at 1280x720. The old code aborted on the first
  // 1000x700 frame (an uncaught cv::Exception from a window clipped to 1280x720).
  const auto dir = make_config_dir("size-change");
  const Renderer renderer(scene::camera_720p(), scene::floor_frame());
  RenderOptions o = noisy_options();
  for (int i = 0; i < 24; ++i) {
    cv::Mat image = frame_of_robot(renderer, o, i);
    if (i >= 8 && i < 12) cv::resize(image, image, cv::Size(1000, 700));
    if (i >= 12 && i < 16) cv::resize(image, image, cv::Size(640, 360), 0, 0, cv::INTER_AREA);
    write_frame(dir, i, image);
  }
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--frontend", broker.frontend,
                  "--no-pace", "--log-level", "warn"});
  REQUIRE(vision.wait_exit(30s) == 0);
  const auto summary = vision.read_line(1s);
  REQUIRE(summary);
  MESSAGE(*summary);
  CHECK(summary_value(*summary, "frames") == 20);  // every frame but the refused ones
  CHECK(summary_value(*summary, "refused_frames") == 4);
  CHECK(summary_value(*summary, "scaled_frames") == 4);
  CHECK(summary_value(*summary, "detections") >= 16);  // robot 1 in every full-size frame at least
  const auto err = vision.stderr_text();
  MESSAGE(err);
  CHECK(err.find("frame of 1000x700 refused") != std::string::npos);
  CHECK(err.find("calibrated at 1280x720") != std::string::npos);
  CHECK(err.find("frame of 640x360 scaled to the working size 1280x720") != std::string::npos);
}

TEST_CASE("swarm-vision explains a bad config and exits with 2") {
  const auto dir = fresh_dir("bad");
  std::ofstream(dir / "vision.toml") << "[camera]\ncalibration = \"camera.yml\"\nfloor = \"floor.yml\"\n"
                                     << "[[robots]]\nid = 1\nfront = \"red\"\nback = \"red\"\n";
  Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string()});
  REQUIRE(vision.wait_exit(10s) == 2);
  const auto err = vision.stderr_text();
  CHECK(err.find("vision.toml:7") != std::string::npos);
  CHECK(err.find("same colour as front") != std::string::npos);

  std::ofstream(dir / "vision.toml") << "[camera]\ncalibration = \"camera.yml\"\nfloor = \"floor.yml\"\n";
  Process missing({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string()});
  REQUIRE(missing.wait_exit(10s) == 2);
  CHECK(missing.stderr_text().find("camera.yml: no such file") != std::string::npos);
}

TEST_CASE("swarm-calibrate intrinsics on rendered chessboard photos writes a camera file within 1 %") {
  const auto dir = fresh_dir("chessboards");
  const auto truth = scene::camera_720p();
  std::vector<std::string> argv = {SWARM_CALIBRATE_PATH, "intrinsics", "--board", "9x6",
                                   "--square",           "0.03",       "--out",   (dir / "camera.yml").string()};
  for (const auto& path : write_chessboard_views(dir, truth)) argv.push_back(path);
  Process cal(argv);
  REQUIRE(cal.wait_exit(60s) == 0);
  const auto cam = load_camera_model((dir / "camera.yml").string());
  REQUIRE(cam);
  for (int i = 0; i < 2; ++i) {
    CHECK(cam->camera_matrix(i, i) == doctest::Approx(truth.camera_matrix(i, i)).epsilon(0.01));
    CHECK(cam->camera_matrix(i, 2) == doctest::Approx(truth.camera_matrix(i, 2)).epsilon(0.01));
  }
  std::string out;
  while (auto line = cal.read_line(100ms)) out += *line + "\n";
  CHECK(out.find("[9/9]") != std::string::npos);  // progress per image
  CHECK(out.find("warning: fewer than 10 views") != std::string::npos);

  Process bad(
      {SWARM_CALIBRATE_PATH, "intrinsics", "--board", "9by6", "--square", "0.03", "--out", "x.yml", argv.back()});
  CHECK(bad.wait_exit(10s) == 2);
  CHECK(bad.stderr_text().find("COLSxROWS") != std::string::npos);
}

TEST_CASE("swarm-calibrate floor from a points file writes a floor frame that maps the points back") {
  const auto dir = fresh_dir("floor");
  const auto camera = scene::camera_720p();
  REQUIRE(save_camera_model(camera, (dir / "camera.yml").string()));
  const FloorMapper truth(camera, scene::floor_frame());
  {
    std::ofstream marks(dir / "marks.toml");
    for (const auto& p : {Vec2(0, 0), Vec2(2.5, 0), Vec2(2.5, 2), Vec2(0, 2), Vec2(1.25, 1)}) {
      const auto px = truth.to_pixel(p, 0.0);
      marks << "[[points]]\nx_m = " << p.x() << "\ny_m = " << p.y() << "\nu_px = " << px.x << "\nv_px = " << px.y
            << "\n";
    }
  }
  Process cal({SWARM_CALIBRATE_PATH, "floor", "--calibration", (dir / "camera.yml").string(), "--points",
               (dir / "marks.toml").string(), "--out", (dir / "floor.yml").string()});
  REQUIRE(cal.wait_exit(20s) == 0);
  const auto floor = load_floor_frame((dir / "floor.yml").string());
  REQUIRE(floor);
  const FloorMapper got(camera, floor.value());
  const auto back = got.to_floor(truth.to_pixel(Vec2(1.7, 0.4), 0.1), 0.1);
  REQUIRE(back);
  CHECK((*back - Vec2(1.7, 0.4)).norm() < 0.002);

  std::ofstream(dir / "three.toml") << "[[points]]\nx_m = 0\ny_m = 0\nu_px = 1\nv_px = 1\n[[points]]\nx_m = 1\ny_m = "
                                       "0\nu_px = 9\nv_px = 1\n[[points]]\nx_m = 0\ny_m = 1\nu_px = 1\nv_px = 9\n";
  Process few({SWARM_CALIBRATE_PATH, "floor", "--calibration", (dir / "camera.yml").string(), "--points",
               (dir / "three.toml").string(), "--out", (dir / "x.yml").string()});
  CHECK(few.wait_exit(20s) == 2);
  CHECK(few.stderr_text().find("at least 4") != std::string::npos);
}

TEST_CASE("swarm-vision check and tune take --config before or after the subcommand") {
  const auto dir = make_config_dir("cli");
  const std::string config = (dir / "vision.toml").string();
  for (const auto& argv : {std::vector<std::string>{SWARM_VISION_PATH, "check", "--config", config},
                           std::vector<std::string>{SWARM_VISION_PATH, "--config", config, "check"}}) {
    Process check(argv);
    REQUIRE(check.wait_exit(10s) == 0);
    const auto line = check.read_line(1s);
    REQUIRE(line);
    CHECK(line->find("3 robots, camera 1280x720") != std::string::npos);
    const auto tags = check.read_line(1s);
    REQUIRE(tags);
    CHECK(tags->find("up to 15 robots told apart") != std::string::npos);  // 6 colours but green: 15 pairs
  }
  // tune opens a window, which this machine cannot: a config without colours makes it stop in
  // tune() itself, which shows that the arguments were accepted in both orders.
  std::ofstream(dir / "plain.toml") << "[camera]\nsource = \"frames\"\n";
  const std::string plain = (dir / "plain.toml").string();
  for (const auto& argv : {std::vector<std::string>{SWARM_VISION_PATH, "tune", "--config", plain},
                           std::vector<std::string>{SWARM_VISION_PATH, "--config", plain, "tune"}}) {
    Process tune(argv);
    REQUIRE(tune.wait_exit(10s) == 2);
    CHECK(tune.stderr_text().find("no colours in use") != std::string::npos);
    CHECK(tune.stderr_text().find("required") == std::string::npos);
  }
}

TEST_CASE("tune and --show say why and exit with 2 where no display can be reached") {
  // Without a display HighGUI's backend aborted the program (exit 134) before a word of ours.
  const auto dir = make_config_dir("no-display");
  write_frame(dir, 0, cv::Mat(720, 1280, CV_8UC3, cv::Scalar(120, 120, 120)));
  const std::string config = (dir / "vision.toml").string();
  const ScopedEnv no_wayland("WAYLAND_DISPLAY", nullptr);
  for (const char* display : {static_cast<const char*>(nullptr), ":9187"}) {  // unset; a server that is not there
    CAPTURE((display ? display : "unset"));
    const ScopedEnv env("DISPLAY", display);
    for (const auto& argv : {std::vector<std::string>{SWARM_VISION_PATH, "tune", "--config", config},
                             std::vector<std::string>{SWARM_VISION_PATH, "--config", config, "--show", "--no-pace"}}) {
      CAPTURE(argv[1]);
      Process vision(argv);
      REQUIRE(vision.wait_exit(20s) == 2);
      const auto err = vision.stderr_text();
      MESSAGE(err);
      CHECK(err.find(display ? "cannot open a window on DISPLAY=:9187" : "needs a display") != std::string::npos);
      CHECK_FALSE(vision.read_line(100ms));  // stopped before the first frame: no summary line
    }
  }
}

TEST_CASE("a replay in which every frame is refused fails with 2 and says why") {
  const auto dir = make_config_dir("all-refused");
  for (int i = 0; i < 3; ++i) write_frame(dir, i, cv::Mat(700, 1000, CV_8UC3, cv::Scalar(120, 120, 120)));
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--frontend", broker.frontend,
                  "--no-pace", "--log-level", "warn"});
  REQUIRE(vision.wait_exit(30s) == 2);
  const auto summary = vision.read_line(1s);
  REQUIRE(summary);
  CHECK(summary_value(*summary, "frames") == 0);
  CHECK(summary_value(*summary, "refused_frames") == 3);
  const auto err = vision.stderr_text();
  MESSAGE(err);
  CHECK(err.find("every one of its 3 frames was refused") != std::string::npos);
}

TEST_CASE("a source that cannot be opened or read exits non-zero") {
  const auto dir = make_config_dir("sources");
  std::filesystem::create_directories(dir / "empty");
  std::filesystem::create_directories(dir / "garbage");
  std::ofstream(dir / "garbage" / "00000.png") << "not a png at all";
  std::ofstream(dir / "garbage.avi") << "not a video at all";
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  for (const std::string& source : {(dir / "missing.avi").string(), (dir / "empty").string(),
                                    (dir / "garbage").string(), (dir / "garbage.avi").string()}) {
    CAPTURE(source);
    Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--source", source, "--frontend",
                    broker.frontend, "--no-pace"});
    const auto code = vision.wait_exit(20s);
    REQUIRE(code);
    CHECK(*code == 2);
    CHECK_FALSE(vision.stderr_text().empty());
  }
}

TEST_CASE("the start-up log counts a folder's images") {
  const auto dir = make_run(3);
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  Process vision(
      {SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--frontend", broker.frontend, "--no-pace"});
  REQUIRE(vision.wait_exit(20s) == 0);
  CHECK(vision.stderr_text().find("(3 images)") != std::string::npos);
}

TEST_CASE("swarm-calibrate intrinsics skips an unreadable file in a folder with a warning") {
  const auto dir = fresh_dir("chessboard-folder");
  std::filesystem::create_directories(dir / "views");
  const auto truth = scene::camera_720p();
  write_chessboard_views(dir / "views", truth);
  std::ofstream(dir / "views" / "view0-broken.png") << "truncated";  // sorts first: the old code stopped here
  Process cal({SWARM_CALIBRATE_PATH, "intrinsics", "--board", "9x6", "--square", "0.03", "--out",
               (dir / "camera.yml").string(), (dir / "views").string()});
  REQUIRE(cal.wait_exit(60s) == 0);
  std::string out;
  while (auto line = cal.read_line(100ms)) out += *line + "\n";
  MESSAGE(out);
  CHECK(out.find("view0-broken.png: warning: cannot read the image (skipped)") != std::string::npos);
  CHECK(out.find("[10/10]") != std::string::npos);
  const auto cam = load_camera_model((dir / "camera.yml").string());
  REQUIRE(cam);
  CHECK(cam->camera_matrix(0, 0) == doctest::Approx(truth.camera_matrix(0, 0)).epsilon(0.01));
}

TEST_CASE("--poses-out scores a rendered replay against its truth, with the recording's stamps") {
  // Two robots driving and a 0.15 m-high cylinder with walls; the frames were recorded at 20 Hz
  // (stamps.txt), replayed as fast as they are processed.
  const auto dir = make_config_dir("poses-out", "height_m = 0.15\n");
  const Renderer renderer(scene::camera_720p(), scene::floor_frame());
  RenderOptions o = RenderOptions::from_config(scene::config("height_m = 0.15\n"));
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.8;
  const int count = 30;
  const std::vector<RenderedObstacle> obstacles = {{2.1, 0.4, 0.10, 0.15}};
  const auto truth_at = [](int i) {
    return std::vector<RenderedRobot>{{1, 0.5 + 0.01 * i, 0.8, 0.0}, {2, 1.5, 0.6 + 0.008 * i, kPi / 2}};
  };
  std::ofstream stamps(dir / "frames" / "stamps.txt");
  for (int i = 0; i < count; ++i) {
    o.seed = static_cast<std::uint64_t>(i + 1);
    write_frame(dir, i, renderer.render(truth_at(i), obstacles, o));
    char name[32];
    std::snprintf(name, sizeof name, "%05d.png", i);
    stamps << name << " " << 1000.0 + 0.05 * i << "\n";
  }
  stamps.close();
  jetswarm::test::BrokerProcess broker(SWARM_BROKER_PATH, {"--log-level", "warn"});
  REQUIRE_FALSE(broker.frontend.empty());
  const auto out = dir / "poses.jsonl";
  Process vision({SWARM_VISION_PATH, "--config", (dir / "vision.toml").string(), "--frontend", broker.frontend,
                  "--no-pace", "--poses-out", out.string(), "--recorded-stamps", "--log-level", "warn"});
  REQUIRE(vision.wait_exit(30s) == 0);
  // The recording's stamps are not this host's clock: no latency can be told from them.
  const auto summary = vision.read_line(1s);
  REQUIRE(summary);
  MESSAGE(*summary);
  CHECK(summary->find("latency_p50_ms n/a latency_p99_ms n/a tracking_latency_p99_ms n/a") != std::string::npos);
  std::ifstream in(out);
  std::string line;
  int lines = 0;
  double robot_err_sum = 0.0, robot_err_max = 0.0, obstacle_err_max = 0.0;
  int robot_poses = 0;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);
    const int i = j.at("frame").get<int>() - 1;  // the source's frame index counts from 1
    REQUIRE(i == lines);
    ++lines;
    CHECK(j.at("stamp_s").get<double>() == doctest::Approx(1000.0 + 0.05 * i).epsilon(1e-9));
    CHECK_FALSE(j.at("refused").get<bool>());
    REQUIRE(j.at("robots").size() == 3);
    for (const auto& truth : truth_at(i)) {
      const auto& r = j.at("robots").at(truth.id - 1);
      REQUIRE(r.at("id").get<int>() == truth.id);
      REQUIRE_FALSE(r.at("lost").get<bool>());
      CHECK(r.at("quality").get<double>() > 0.5);
      const double e = std::hypot(r.at("x_m").get<double>() - truth.x_m, r.at("y_m").get<double>() - truth.y_m);
      CHECK(std::abs(wrap_angle(r.at("heading_rad").get<double>() - truth.heading_rad)) < 0.02);
      robot_err_sum += e;
      robot_err_max = std::max(robot_err_max, e);
      ++robot_poses;
    }
    CHECK(j.at("robots").at(2).at("lost").get<bool>());  // robot 3 is configured but absent
    REQUIRE(j.at("obstacles").size() == 1);
    const auto& c = j.at("obstacles").at(0);
    obstacle_err_max = std::max(obstacle_err_max, std::hypot(c.at("x_m").get<double>() - obstacles[0].x_m,
                                                             c.at("y_m").get<double>() - obstacles[0].y_m));
    CHECK(c.at("radius_m").get<double>() == doctest::Approx(0.10).epsilon(0.03));
  }
  CHECK(lines == count);
  MESSAGE("robots: mean " << 1e3 * robot_err_sum / robot_poses << " mm, max " << 1e3 * robot_err_max
                          << " mm; obstacle centre max " << 1e3 * obstacle_err_max << " mm");
  CHECK(robot_err_sum / robot_poses < 0.0005);
  CHECK(robot_err_max < 0.002);
  CHECK(obstacle_err_max < 0.006);
}

TEST_CASE("swarm-vision cameras lists the V4L2 devices without a config") {
  Process cameras({SWARM_VISION_PATH, "cameras"});
  REQUIRE(cameras.wait_exit(30s) == 0);
  const auto line = cameras.read_line(1s);
  REQUIRE(line);
  MESSAGE(*line);  // this machine has no camera: "no V4L2 devices ..."; with one, its device path
  CHECK((line->starts_with("no V4L2 devices") || line->starts_with("/dev/video")));
  Process no_config({SWARM_VISION_PATH, "check"});
  CHECK(no_config.wait_exit(10s) == 2);
  CHECK(no_config.stderr_text().find("--config is required") != std::string::npos);
}

TEST_CASE("swarm-calibrate says why and exits with 2 on a bad --log-level or a floor without points or markers") {
  const auto dir = make_config_dir("calibrate-args");
  const std::string camera = (dir / "camera.yml").string();
  Process level({SWARM_CALIBRATE_PATH, "--log-level", "loud", "floor", "--calibration", camera, "--aruco", camera,
                 "--out", (dir / "new-floor.yml").string()});
  CHECK(level.wait_exit(10s) == 2);
  CHECK(level.stderr_text().find("swarm-calibrate: unknown --log-level loud") != std::string::npos);
  Process neither({SWARM_CALIBRATE_PATH, "floor", "--calibration", camera, "--out", (dir / "new-floor.yml").string()});
  CHECK(neither.wait_exit(10s) == 2);
  CHECK(neither.stderr_text().find("swarm-calibrate: floor: give --points or --aruco") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(dir / "new-floor.yml"));
}

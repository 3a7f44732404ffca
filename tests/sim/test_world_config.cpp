// swarm-sim world writes its robots' configs with the robot's own writer: every robot-side setting of a
// scenario reaches the swarm-fw processes (issue 17: the limit cycle, the arena and the tracking gains
// were dropped by a hand-written writer).
#include <doctest/doctest.h>

#include <unistd.h>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include "jetswarm/bus/client.hpp"

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/fw/run_config.hpp"
#include "jetswarm/model/control_config.hpp"
#include "jetswarm/sim/bus_report.hpp"
#include "jetswarm/sim/scenario.hpp"
#include "jetswarm/sim/world.hpp"
#include "jetswarm/test/temp_dir.hpp"
#ifdef JETSWARM_WITH_RENDER
#include "jetswarm/sim/rendered_camera.hpp"
#include "jetswarm/vision/camera.hpp"
#include "jetswarm/vision/config.hpp"
#include "jetswarm/vision/pipeline.hpp"
#endif

using namespace jetswarm;

namespace {

std::string text_of(double v) {
  std::ostringstream out;
  out << std::setprecision(17) << v;
  return out.str();
}

// A scenario that sets every key of jetswarm::model's table a scenario can set, each away from its
// default (and within its bounds), every flag flipped; `expected` gets the same values.
std::string scenario_setting_every_key(model::ControlConfig& expected) {
  std::map<std::string, std::string> tables;  // scenario table -> its lines
  for (const auto& k : model::number_keys()) {
    if (k.scenario_table.empty()) continue;
    k.field(expected) = model::default_of(k) + 0.125;
    tables[std::string(k.scenario_table)] += std::string(k.key) + " = " + text_of(k.field(expected)) + "\n";
  }
  for (const auto& k : model::flag_keys()) {
    if (k.scenario_table.empty()) continue;
    k.field(expected) = !model::default_of(k);
    tables[std::string(k.scenario_table)] += std::string(k.key) + (k.field(expected) ? " = true\n" : " = false\n");
  }
  std::string text =
      "name = \"every key\"\nduration_s = 1.0\n"
      "[[robots]]\nid = 1\nstart = [0.0, 0.0, 0.0]\n[[robots]]\nid = 2\nstart = [-0.3, 0.0, 0.0]\n"
      "[leader]\nid = 1\ntask = \"idle\"\n[formation]\npreset = \"column\"\nspacing_m = 0.3\n";
  for (const auto& [table, lines] : tables) text += "[" + table + "]\n" + lines;
  return text;
}

}  // namespace

TEST_CASE("every key a scenario sets reaches its world's robots: scenario file -> robot config file -> swarm-fw") {
  model::ControlConfig expected;
  expected.robot.safety.body_radius_m = 0.07;
  const std::string text = scenario_setting_every_key(expected);
  CAPTURE(text);
  const sim::Scenario sc = sim::parse_scenario(text, "every_key.toml");
  const fw::RunConfig rc =
      fw::parse_run_config(sim::robot_config_toml(sc, 2, "tcp://127.0.0.1:1", "tcp://127.0.0.1:2"), "robot.toml");
  CHECK(rc.app.id == 2);
  CHECK(rc.board.kind == fw::BoardKind::sim);
  CHECK(rc.frontend == "tcp://127.0.0.1:1");
  model::ControlConfig got = rc.app.control;
  for (const auto& k : model::number_keys()) {
    CAPTURE(k.key);
    if (k.scenario_table.empty()) continue;
    CHECK(k.field(got) == k.field(expected));
    CHECK(k.field(got) != model::default_of(k));
  }
  for (const auto& k : model::flag_keys()) {
    CAPTURE(k.key);
    if (!k.scenario_table.empty()) CHECK(k.field(got) == k.field(expected));
  }
}

TEST_CASE("a scenario's control rate, bodies and arena are its robots' too") {
  const std::string path = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/paper_d_swarm_obstacle.toml";
  sim::Scenario sc = sim::load_scenario(path);
  sc.control.robot.safety.arena = control::Arena{{0.0, 0.0}, {5.0, 4.0}};
  const fw::RunConfig rc = fw::parse_run_config(
      sim::robot_config_toml(sc, sc.robots.at(1).id, "tcp://127.0.0.1:1", "tcp://127.0.0.1:2"), "robot.toml");
  CHECK(rc.app.control.rate_hz == sc.control.rate_hz);
  CHECK(rc.app.control.robot.safety.body_radius_m == sc.body_radius_m);
  CHECK(rc.app.control.robot.safety.safety_distance_m == sc.control.robot.safety.safety_distance_m);
  REQUIRE(rc.app.control.robot.safety.arena.has_value());
  CHECK(rc.app.control.robot.safety.arena->max_m.y() == 4.0);
}

TEST_CASE("swarm-sim report: the groups a recording's states confirm are checked against the scenario's") {
  const auto sc = sim::load_scenario(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/system_two_groups.toml");
  const auto state = [](int id, std::optional<std::string> group) {
    bus::RobotState s;
    s.id = static_cast<std::uint16_t>(id);
    s.group = std::move(group);
    const auto b = bus::encode(s);
    return sim::BusRecord{bus::state_topic(s.id), 0, b};
  };
  std::vector<sim::BusRecord> records;
  for (int id : {1, 2, 3}) records.push_back(state(id, "red"));
  for (int id : {4, 5, 6}) records.push_back(state(id, "blue"));
  records.push_back(state(6, std::nullopt));  // its last word: in no group
  const auto on_bus = sim::groups_from_bus(records);
  CHECK(on_bus.at(2) == std::optional<std::string>("red"));
  CHECK_FALSE(on_bus.at(6).has_value());
  const auto wrong = sim::group_mismatches(sc, on_bus);
  REQUIRE(wrong.size() == 1);
  CHECK(wrong[0] == "robot 6: in no group on the bus, in group 'blue' in the scenario");
}

TEST_CASE("several cameras: [camera] count and [[cameras]] are read and checked, the grid covers the extent") {
  const std::string base =
      "duration_s = 10.0\n[[robots]]\nid = 1\nstart = [0.6, 1.0, 0.0]\n[leader]\nid = 1\n"
      "task = \"path\"\nwaypoints_m = [[0.6, 1.0], [2.4, 1.0]]\nspeed_mps = 0.1\n";
  const auto two = sim::parse_scenario(base + "[camera]\ncount = 2\noverlap_m = 0.3\nsize_px = [640, 480]\n", "two");
  CHECK(two.camera.count == 2);
  CHECK(two.camera.overlap_m == 0.3);
  CHECK_THROWS_WITH_AS(sim::parse_scenario(base + "[camera]\ncount = 3\n", "three"), doctest::Contains("count"),
                       ConfigError);
  const auto explicit_cams = sim::parse_scenario(
      base +
          "[[cameras]]\nid = 4\nposition_m = [1.0, 1.0, 2.0]\n[[cameras]]\nid = 7\nposition_m = [2.0, 1.0, 2.0]\n"
          "distortion = [0.0, 0.0, 0.0, 0.0, 0.0]\n",
      "explicit");
  REQUIRE(explicit_cams.camera.cameras.size() == 2);
  CHECK(explicit_cams.camera.count == 2);
  CHECK(explicit_cams.camera.cameras[1].id == 7);
  CHECK(explicit_cams.camera.cameras[1].distortion[0] == 0.0);
  CHECK_THROWS_WITH_AS(sim::parse_scenario(base + "[[cameras]]\nid = 1\nposition_m = [1.0, 1.0, 0.0]\n", "low"),
                       doctest::Contains("position_m"), ConfigError);
}

TEST_CASE("several cameras: a recording without sim/truth is scored on the fused pose, one per robot") {
  const auto sc = sim::parse_scenario(
      "duration_s = 10.0\n[[robots]]\nid = 1\nstart = [0.0, 0.0, 0.0]\n[leader]\nid = 1\ntask = \"idle\"\n", "two");
  std::vector<sim::BusRecord> records;
  for (int k = 0; k < 4; ++k) {
    bus::Poses p;
    p.camera_id = static_cast<std::uint16_t>(k % 2);
    p.capture_time_s = 1.0 + 0.016 * k;
    // The two cameras' calibrations put the standing robot 4 mm apart; equal weights.
    p.robots = {{1, k % 2 ? 1.004 : 1.0, 1.0, 0.0, 1.0, false}};
    const auto bytes = bus::encode(p);
    records.push_back({std::string(bus::kPosesTopic), 0, bytes});
  }
  const auto samples = sim::samples_from_bus(sc, records);
  REQUIRE(samples.size() == 4);
  CHECK(samples[0].robots[0].truth.x_m == 1.0);  // camera 0 alone so far
  // Then both fused (it alternated between 1.000 and 1.004, one camera's frame after the other's).
  for (std::size_t i = 1; i < samples.size(); ++i) CHECK(samples[i].robots[0].truth.x_m == doctest::Approx(1.002));
}

TEST_CASE(
    "world --wheels-bind: the robot configs carry the world's own endpoint, and wheels sent there drive the robot") {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-wheels-bind-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  const auto sc = sim::parse_scenario(
      "duration_s = 10.0\n[[robots]]\nid = 1\nstart = [0.0, 0.0, 0.0]\n[[robots]]\nid = 2\nstart = [0.0, 1.0, 0.0]\n"
      "[leader]\nid = 1\ntask = \"idle\"\n[camera]\nlatency_s = 0.0\n",
      "wheels_bind.toml");
  // The broker's two sides, bound here: the world publishes to `frontend` and reads `backend`.
  zmq::context_t ctx(1);
  auto bound = bus::SocketOptions::bound();
  bus::Subscriber frontend(ctx, "tcp://127.0.0.1:*", bound);
  frontend.subscribe(sim::kTruthTopic);
  bus::Publisher backend(ctx, "tcp://127.0.0.1:*", bound);
  sim::WorldOptions opt;
  opt.frontend = frontend.endpoint();
  opt.backend = backend.endpoint();
  opt.robot_configs_dir = dir.string();
  opt.wheels_bind = "tcp://127.0.0.1:*";
  opt.duration_s = 4.0;
  int world_rc = -1;
  std::thread world([&] { world_rc = sim::run_world(sc, opt); });

  const auto cfg_path = dir / "robot_1.toml";
  for (int i = 0; i < 100 && !std::filesystem::exists(cfg_path); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::ifstream in(cfg_path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fw::RunConfig rc = fw::parse_run_config(text, cfg_path.string());
  CHECK(rc.frontend == opt.frontend);
  REQUIRE(rc.wheels_endpoint.starts_with("tcp://127.0.0.1:"));
  CHECK(rc.wheels_endpoint != "tcp://127.0.0.1:*");  // the port the world bound, not the pattern

  // Robot 1's sim board drives forward at 0.2 m/s on the direct link; robot 2 gets nothing and stays.
  bus::Publisher wheels(ctx, rc.wheels_endpoint);
  double x1 = 0.0, x2 = 0.0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (std::chrono::steady_clock::now() < until) {
    wheels.publish(bus::Wheels{1, 0.0, 0.2, 0.2});
    if (auto r = frontend.receive_raw(std::chrono::milliseconds(20));
        r && r->topic.to_string_view() == sim::kTruthTopic)
      if (auto p = bus::decode<bus::Poses>(
              bus::Bytes(static_cast<const std::uint8_t*>(r->payload.data()), r->payload.size())))
        for (const auto& e : p.value().robots) (e.id == 1 ? x1 : x2) = e.x_m;
  }
  world.join();
  CHECK(world_rc == 0);
  CHECK(x1 > 0.2);  // about 0.2 m/s for 2-3 s
  CHECK(std::abs(x2) < 1e-9);
  std::filesystem::remove_all(dir);
}

#ifdef JETSWARM_WITH_RENDER
TEST_CASE("a rendered camera's swarm-vision config (--camera-configs) is the one its in-process pipeline runs") {
  // Given the two-camera scenario's second camera, once in-process and once as files for a swarm-vision process.
  const sim::Scenario sc = sim::load_scenario(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/cams_two_crossing.toml");
  const auto all = sim::render_cameras(sc);
  REQUIRE(all.size() == 2);
  sim::RenderedCamera in_process(sc, all[1], all);
  sim::RenderedCamera streamed(sc, all[1], all);
  test::TempDir dir("jetswarm-camera-configs");
  const auto path = streamed.write_vision_config(dir.path.string(), "zmq:tcp://127.0.0.1:7000#1", "tcp://127.0.0.1:1");
  REQUIRE(path);
  // When swarm-vision loads them as it does any config (config, intrinsics, floor calibration) ...
  const auto cfg = vision::load_vision_config(path.value());
  REQUIRE(cfg);
  CHECK(cfg.value().camera.id == 1);
  CHECK(cfg.value().camera.source == "zmq:tcp://127.0.0.1:7000#1");
  CHECK(cfg.value().frontend == "tcp://127.0.0.1:1");
  CHECK(cfg.value().camera.border_fade_px > 0.0);
  const auto cam = vision::load_camera_model(cfg.value().camera.calibration_file);
  REQUIRE(cam);
  const auto floor = vision::load_floor_frame(cfg.value().camera.floor_file);
  REQUIRE(floor);
  // ... its pipeline on the frame the world streams gives the in-process pipeline's poses: the same config,
  // calibration error included (0.1 um: the calibration files' decimal digits).
  bus::Poses truth;
  truth.capture_time_s = 10.0;
  truth.robots.push_back({1, 1.55, 1.02, 0.3, 1.0, false});
  const bus::Poses expected = in_process.capture(truth);
  vision::Pipeline pipeline(cam.value(), floor.value(), cfg.value());
  const auto got = pipeline.process(streamed.render(truth), truth.capture_time_s);
  REQUIRE(expected.robots.size() == 1);
  REQUIRE(got.poses.size() == 1);
  CHECK_FALSE(expected.robots[0].lost);
  CHECK_FALSE(got.poses[0].lost);
  CHECK(got.poses[0].x_m == doctest::Approx(expected.robots[0].x_m).epsilon(1e-7));
  CHECK(got.poses[0].y_m == doctest::Approx(expected.robots[0].y_m).epsilon(1e-7));
  CHECK(got.poses[0].heading_rad == doctest::Approx(expected.robots[0].heading_rad).epsilon(1e-7));
  CHECK(got.poses[0].quality == doctest::Approx(expected.robots[0].quality).epsilon(1e-7));
  CHECK(got.camera_id == expected.camera_id);
  // The floor calibration is the camera's with its calibration error, not the true placement.
  CHECK(std::abs(expected.robots[0].x_m - 1.55) < 0.01);
}
#endif

// jetswarm::foxglove::Converter: what a poses frame and the newest commands turn into on the Foxglove
// channels (the scene, the transforms, the plot messages).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/foxglove/convert.hpp"
#include "jetswarm/foxglove/mcap_sink.hpp"
#include "jetswarm/mcap/reader.hpp"
#include "jetswarm/test/temp_dir.hpp"

using namespace jetswarm;
using nlohmann::json;

namespace {

constexpr std::uint64_t kT0_ns = 1'700'000'000'123'456'789ULL;

std::size_t channel(std::string_view topic) {
  const auto all = foxglove::channels();
  const auto it = std::find_if(all.begin(), all.end(), [&](const auto& c) { return c.topic == topic; });
  REQUIRE(it != all.end());
  return static_cast<std::size_t>(it - all.begin());
}

std::vector<foxglove::Message> feed(foxglove::Converter& c, const bus::Message& m, std::uint64_t t_ns = kT0_ns) {
  const auto payload = bus::encode(m);
  std::vector<foxglove::Message> out;
  c.on_bus(bus::topic_of(m), std::as_bytes(std::span(payload)), t_ns, out);
  return out;
}

json on(const std::vector<foxglove::Message>& out, std::string_view topic) {
  const auto ch = channel(topic);
  for (const auto& m : out)
    if (m.channel == ch) return json::parse(m.json);
  FAIL("no message on " << topic);
  return {};
}

// Robots 1, 2, 3 heading +x in a column of 0.3 m: each follower's offset point (d ahead of its axle)
// 0.3 m per place behind the leader's axle, where the preset "column" of spacing 0.3 puts it.
double column_x(int place) { return place == 0 ? 0.0 : -0.3 * place - foxglove::default_options().offset_d_m; }
bus::Poses three_robots(double x0 = 0.0) {
  bus::Poses p;
  p.frame_seq = 7;
  p.capture_time_s = 12.5;
  for (std::uint16_t id = 1; id <= 3; ++id) p.robots.push_back({id, x0 + column_x(id - 1), 1.0, 0.0, 1.0, false});
  return p;
}

bus::RobotState state(std::uint16_t id, std::optional<std::string> group) {
  bus::RobotState s;
  s.id = id;
  s.stamp_s = 1.0;
  s.mode = bus::Mode::formation;
  s.v_mps = 0.1 * id;
  s.w_radps = 0.01;
  s.left_mps = 0.09;
  s.right_mps = 0.11;
  s.group = std::move(group);
  return s;
}

const json* entity(const json& scene, const std::string& id) {
  for (const auto& e : scene["entities"])
    if (e["id"] == id) return &e;
  return nullptr;
}

std::vector<std::string> ids_starting(const json& scene, std::string_view prefix) {
  std::vector<std::string> ids;
  for (const auto& e : scene["entities"]) {
    const auto id = e["id"].get<std::string>();
    if (id.rfind(prefix, 0) == 0) ids.push_back(id);
  }
  return ids;
}

}  // namespace

TEST_CASE("the channels are the table's: scene, transforms and the two plot messages, each with its JSON Schema") {
  const auto all = foxglove::channels();
  REQUIRE(all.size() == 4);
  CHECK(all[channel("/jetswarm/scene")].schema_name == "foxglove.SceneUpdate");
  CHECK(all[channel("/tf")].schema_name == "foxglove.FrameTransforms");
  CHECK(all[channel("/jetswarm/formation_error")].schema_name == "jetswarm.FormationError");
  CHECK(all[channel("/jetswarm/speed")].schema_name == "jetswarm.RobotSpeeds");
  for (const auto& c : all) {
    const auto schema = json::parse(c.json_schema);
    CHECK(schema["title"] == c.schema_name);
    CHECK(schema["type"] == "object");
  }
}

TEST_CASE("a poses frame of 3 robots makes a scene with 3 robot entities, 3 transforms and Foxglove stamps") {
  foxglove::Converter c;
  const auto out = feed(c, three_robots());
  REQUIRE(out.size() == 4);
  const auto scene = on(out, "/jetswarm/scene");
  CHECK(ids_starting(scene, "robot/") == std::vector<std::string>{"robot/1", "robot/2", "robot/3"});
  const auto* r2 = entity(scene, "robot/2");
  REQUIRE(r2 != nullptr);
  CHECK((*r2)["frame_id"] == "floor");
  CHECK((*r2)["timestamp"]["sec"] == kT0_ns / 1'000'000'000ULL);
  CHECK((*r2)["timestamp"]["nsec"] == kT0_ns % 1'000'000'000ULL);
  CHECK((*r2)["cylinders"][0]["pose"]["position"]["x"].get<double>() == doctest::Approx(column_x(1)));
  CHECK((*r2)["cylinders"][0]["size"]["x"].get<double>() ==
        doctest::Approx(2 * foxglove::default_options().body_radius_m));
  CHECK((*r2)["texts"][0]["text"] == "2");
  CHECK((*r2)["arrows"].size() == 1);
  CHECK(scene["deletions"].empty());  // nothing shown before

  const auto tf = on(out, "/tf");
  REQUIRE(tf["transforms"].size() == 3);
  CHECK(tf["transforms"][0]["parent_frame_id"] == "floor");
  CHECK(tf["transforms"][0]["child_frame_id"] == "robot_1");
}

TEST_CASE("a heading turns the body and the transform about z") {
  foxglove::Converter c;
  bus::Poses p;
  p.robots.push_back({4, 1.0, 2.0, M_PI / 2.0, 1.0, false});
  const auto out = feed(c, p);
  const auto q = on(out, "/tf")["transforms"][0]["rotation"];
  CHECK(q["z"].get<double>() == doctest::Approx(std::sqrt(0.5)));
  CHECK(q["w"].get<double>() == doctest::Approx(std::sqrt(0.5)));
  const auto scene = on(out, "/jetswarm/scene");
  CHECK((*entity(scene, "robot/4"))["arrows"][0]["pose"]["orientation"]["z"].get<double>() ==
        doctest::Approx(std::sqrt(0.5)));
}

TEST_CASE("robots are coloured by group as the dashboard does: by the group's place among the groups, grey for none") {
  foxglove::Converter c;
  feed(c, state(1, "a"));
  feed(c, state(2, "b"));
  feed(c, state(3, std::nullopt));
  const auto scene = on(feed(c, three_robots()), "/jetswarm/scene");
  const auto rgb = [&](int id) {
    const auto& col = (*entity(scene, "robot/" + std::to_string(id)))["cylinders"][0]["color"];
    return std::lround(col["r"].get<double>() * 255) << 16 | std::lround(col["g"].get<double>() * 255) << 8 |
           std::lround(col["b"].get<double>() * 255);
  };
  CHECK(rgb(1) == 0x4fc3f7);  // operator/dashboard/web/map.js GROUP_COLOURS[0]
  CHECK(rgb(2) == 0xff8a65);  // ... [1]
  CHECK(rgb(3) == 0x666666);  // in no group
}

TEST_CASE("set points stand where the formation says: a column of spacing 0.3 behind the leader") {
  foxglove::Converter c;
  bus::FormationCmd f;
  f.seq = 1;
  f.leader_id = 1;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.members = {2, 3};
  CHECK(feed(c, f).empty());  // a command only changes what the next frame draws
  const auto out = feed(c, three_robots());
  const auto scene = on(out, "/jetswarm/scene");
  const auto* formation = entity(scene, "formation/default");
  REQUIRE(formation != nullptr);
  // One disc per follower on its set point, and a line from each leader to it.
  const auto& discs = (*formation)["cylinders"];
  REQUIRE(discs.size() == 2);
  for (std::size_t k = 0; k < 2; ++k) {
    CHECK(discs[k]["pose"]["position"]["x"].get<double>() == doctest::Approx(column_x(static_cast<int>(k) + 1)));
    CHECK(discs[k]["pose"]["position"]["y"].get<double>() == doctest::Approx(1.0));
    CHECK(discs[k]["size"]["x"].get<double>() == doctest::Approx(2 * foxglove::default_options().body_radius_m));
  }
  REQUIRE((*formation)["lines"].size() == 1);
  CHECK((*formation)["lines"][0]["points"].size() == 4);  // 1 -> 2, 1 -> 3 (the column's leader is 1)
  // The robots stand on their set points: no formation error.
  const auto errors = on(out, "/jetswarm/formation_error");
  REQUIRE(errors["robots"].size() == 2);
  CHECK(errors["robots"][0]["id"] == 2);
  CHECK(errors["robots"][0]["error_m"].get<double>() == doctest::Approx(0.0));
  CHECK(errors["robots"][1]["id"] == 3);

  // Robot 3 one decimetre off its set point (sideways, which moves no set point: 3's is placed from
  // the leader's pose): its error says so.
  auto moved = three_robots();
  moved.robots[2].y_m += 0.1;
  const auto later = on(feed(c, moved), "/jetswarm/formation_error");
  CHECK(later["robots"][1]["error_m"].get<double>() == doctest::Approx(0.1));
}

TEST_CASE("obstacles are drawn as cylinders with their safety circle, goals with a flag") {
  foxglove::Converter c;
  bus::Obstacles o;
  o.circles = {{1.0, 1.0, 0.2}, {2.0, 0.5, 0.1}};
  feed(c, o);
  bus::GoalCmd g;
  g.seq = 3;
  g.x_m = 2.5;
  g.y_m = 1.5;
  g.speed_mps = 0.1;
  feed(c, g);
  const auto scene = on(feed(c, three_robots()), "/jetswarm/scene");
  CHECK(ids_starting(scene, "obstacle/").size() == 2);
  const auto* o0 = entity(scene, "obstacle/0");
  REQUIRE(o0 != nullptr);
  CHECK((*o0)["cylinders"][0]["size"]["x"].get<double>() == doctest::Approx(0.4));
  const auto& ring = (*o0)["lines"][0]["points"][0];
  CHECK(std::hypot(ring["x"].get<double>() - 1.0, ring["y"].get<double>() - 1.0) ==
        doctest::Approx(0.2 + foxglove::default_options().safety_margin_m));
  const auto* goal = entity(scene, "goal/default");
  REQUIRE(goal != nullptr);
  CHECK((*goal)["cylinders"][0]["pose"]["position"]["x"].get<double>() == doctest::Approx(2.5));
}

TEST_CASE("applied speeds come from each robot's newest state") {
  foxglove::Converter c;
  feed(c, state(2, ""));
  const auto speeds = on(feed(c, three_robots()), "/jetswarm/speed");
  REQUIRE(speeds["robots"].size() == 1);
  CHECK(speeds["robots"][0]["id"] == 2);
  CHECK(speeds["robots"][0]["v_mps"].get<double>() == doctest::Approx(0.2));
  CHECK(speeds["robots"][0]["mode"] == "formation");
}

TEST_CASE("each robot leaves a trail of its recent poses, redrawn once a second and kept in between") {
  foxglove::Converter c;
  std::vector<json> scenes;
  for (int k = 0; k <= 5; ++k)
    scenes.push_back(
        on(feed(c, three_robots(0.1 * k), kT0_ns + static_cast<std::uint64_t>(k) * 250'000'000U), "/jetswarm/scene"));
  CHECK(entity(scenes[0], "trail/1") == nullptr);  // one pose is no line yet
  const auto* first = entity(scenes[1], "trail/1");
  REQUIRE(first != nullptr);
  CHECK((*first)["lines"][0]["points"].size() == 2);
  for (int k = 2; k <= 4; ++k) {
    CHECK(entity(scenes[static_cast<std::size_t>(k)], "trail/1") == nullptr);  // not resent within 1 s...
    CHECK(scenes[static_cast<std::size_t>(k)]["deletions"].empty());           // ...and not deleted either
  }
  const auto* again = entity(scenes[5], "trail/1");  // 1 s after the first
  REQUIRE(again != nullptr);
  CHECK((*again)["lines"][0]["points"].size() == 6);
}

TEST_CASE("a robot that leaves the poses frame is deleted from the scene, with its trail") {
  foxglove::Converter c;
  feed(c, three_robots(), kT0_ns);
  feed(c, three_robots(0.1), kT0_ns + 300'000'000U);  // robot 3's trail is sent
  auto two = three_robots(0.2);
  two.robots.pop_back();
  const auto scene = on(feed(c, two, kT0_ns + 600'000'000U), "/jetswarm/scene");
  std::vector<std::string> deleted;
  for (const auto& d : scene["deletions"]) {
    CHECK(d["type"] == 0);  // MATCHING_ID
    deleted.push_back(d["id"].get<std::string>());
  }
  CHECK(deleted == std::vector<std::string>{"robot/3", "trail/3"});
  CHECK(entity(scene, "robot/3") == nullptr);
}

TEST_CASE("full_updates: every scene deletes all and resends everything, the trail too") {
  auto o = foxglove::default_options();
  o.full_updates = true;
  foxglove::Converter c(o);
  json scene;
  for (int k = 0; k <= 3; ++k)
    scene =
        on(feed(c, three_robots(0.1 * k), kT0_ns + static_cast<std::uint64_t>(k) * 250'000'000U), "/jetswarm/scene");
  REQUIRE(scene["deletions"].size() == 1);
  CHECK(scene["deletions"][0]["type"] == 1);  // ALL
  const auto* trail = entity(scene, "trail/2");
  REQUIRE(trail != nullptr);
  CHECK((*trail)["lines"][0]["points"].size() == 4);
}

TEST_CASE("frames closer than frame_period_s to the last one drawn only update the converter") {
  auto o = foxglove::default_options();
  o.frame_period_s = 1.0 / 30.0;
  foxglove::Converter c(o);
  CHECK(feed(c, three_robots(), kT0_ns).size() == 4);
  CHECK(feed(c, three_robots(), kT0_ns + 16'000'000U).empty());  // 60 Hz camera: every other frame drawn
  CHECK(feed(c, three_robots(), kT0_ns + 34'000'000U).size() == 4);
}

TEST_CASE("nothing comes out for an unknown topic, a corrupt payload or a command") {
  foxglove::Converter c;
  std::vector<foxglove::Message> out;
  const auto payload = bus::encode(three_robots());
  c.on_bus("not/a/topic", std::as_bytes(std::span(payload)), kT0_ns, out);
  CHECK(out.empty());
  const std::vector<std::byte> junk(16, std::byte{0x5a});
  c.on_bus("poses", junk, kT0_ns, out);
  CHECK(out.empty());
  bus::EstopCmd e;
  e.seq = 1;
  CHECK(feed(c, e).empty());
}

TEST_CASE("McapSink writes each channel once with its JSON Schema, messages as json, at most 30 frames a second") {
  test::TempDir dir;
  const auto file = (dir.path / "fox.mcap").string();
  {
    auto writer = mcap::Writer::create(file);
    REQUIRE(writer.ok());
    foxglove::McapSink sink(*writer.value());
    // 60 camera frames a second for one second: 30 drawn (each 1/60 s; every other one is closer than
    // 1/30 s to the last drawn), each on the 4 channels.
    for (int k = 0; k < 60; ++k) {
      const auto payload = bus::encode(three_robots());
      const auto t_ns = kT0_ns + static_cast<std::uint64_t>(k) * 1'000'000'000U / 60U;
      REQUIRE(sink.on_bus("poses", std::as_bytes(std::span(payload)), t_ns).ok());
    }
    CHECK(sink.messages_written() == 30 * 4);
    REQUIRE(writer.value()->close().ok());
  }
  auto reader = mcap::Reader::open(file);
  REQUIRE(reader.ok());
  std::map<std::string, int> counts;
  while (auto m = reader.value().next()) {
    ++counts[std::string(m->topic)];
    CHECK(json::accept(m->payload.begin(), m->payload.end()));
  }
  CHECK(reader.value().complete());
  REQUIRE(reader.value().channels().size() == foxglove::channels().size());
  for (const auto& [id, c] : reader.value().channels()) {
    CHECK(c.message_encoding == "json");
    const auto& s = reader.value().schemas().at(c.schema_id);
    CHECK(s.encoding == "jsonschema");
    CHECK(foxglove::channels()[channel(c.topic)].schema_name == s.name);
    CHECK(counts[c.topic] == 30);
  }
}

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <flatbuffers/flatbuffers.h>

#include <cmath>
#include <limits>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/bus/rejections.hpp"
#include "jetswarm/bus/topics.hpp"
#include "jetswarm_generated.h"

using namespace jetswarm::bus;
namespace w = jetswarm::wire;

namespace {

Poses sample_poses() {
  Poses p;
  p.frame_seq = 42;
  p.capture_time_s = 1234.5;
  p.robots = {{1, 0.5, 1.25, 0.3, 0.9, false}, {2, -2.0, 3.0, -3.0, 0.1, true}};
  return p;
}

RobotState sample_state() {
  RobotState s;
  s.id = 7;
  s.stamp_s = 99.25;
  s.mode = Mode::formation_fallback;
  s.pose = {1.0, 2.0, 0.5};
  s.v_mps = 0.12;
  s.w_radps = -0.4;
  s.left_mps = 0.1;
  s.right_mps = 0.14;
  s.pose_age_s = 0.05;
  s.battery_v = 11.9;
  s.last_error = "i2c: NACK at 0x60";
  s.firmware_version = "0.1.0";
  s.loop_period_mean_s = 0.02;
  s.loop_period_max_s = 0.031;
  s.loop_overruns = 3;
  s.echoed = {1, 2, 3, 4, 5};
  return s;
}

template <class T>
T round_trip(const T& m) {
  const auto buf = encode(m);
  auto d = decode<T>(buf);
  REQUIRE_MESSAGE(d.ok(), (d.ok() ? "" : d.error().message()));
  return d.value();
}

template <class T>
DecodeError rejection(const T& m) {
  const auto buf = encode(m);
  const auto d = decode<T>(buf);
  REQUIRE_FALSE(d.ok());
  return d.error();
}

}  // namespace

TEST_CASE("topic helpers end ids with '/' so that state/1/ is not a prefix of state/10/") {
  CHECK(state_topic(1) == "state/1/");
  CHECK(pose_topic(65535) == "pose/65535/");
  CHECK(wheels_topic(0) == "wheels/0/");
  CHECK_FALSE(state_topic(10).starts_with(state_topic(1)));
  CHECK(state_topic(10).starts_with(kStatePrefix));
}

TEST_CASE("parse_topic accepts the documented topics and nothing else") {
  CHECK(parse_topic("poses")->kind == TopicKind::poses);
  CHECK(parse_topic("cmd/estop")->kind == TopicKind::estop);
  const auto s = parse_topic("state/12/");
  REQUIRE(s);
  CHECK(s->kind == TopicKind::state);
  CHECK(*s->id == 12);
  for (const char* bad : {"state/1", "state/01/", "state//", "state/1/x", "state/65536/", "state/-1/", "cmd/dance",
                          "pose", "", "posesx", "stats/broker/"})
    CHECK_MESSAGE(!parse_topic(bad), bad);
  CHECK(is_latched("cmd/goal"));
  CHECK(is_latched("obstacles"));
  CHECK_FALSE(is_latched("poses"));
  CHECK_FALSE(is_latched("state/1/"));
}

TEST_CASE("every payload survives encode then decode") {
  const auto p = round_trip(sample_poses());
  CHECK(p.frame_seq == 42);
  CHECK(p.capture_time_s == 1234.5);
  REQUIRE(p.robots.size() == 2);
  CHECK(p.robots[1].id == 2);
  CHECK(p.robots[1].x_m == -2.0);
  CHECK(p.robots[1].heading_rad == -3.0);
  CHECK(p.robots[1].lost);
  CHECK(p.robots[0].quality == 0.9);

  const auto sp = round_trip(SinglePose{5, 1.5, {3, 1, 2, 0.1, 1.0, false}});
  CHECK(sp.pose.id == 3);
  CHECK(sp.frame_seq == 5);

  const auto o = round_trip(Obstacles{2.0, {{4.4, 7.2, 0.2}, {1, 1, 0.5}}});
  REQUIRE(o.circles.size() == 2);
  CHECK(o.circles[0].radius_m == 0.2);

  const auto s = round_trip(sample_state());
  CHECK(s.id == 7);
  CHECK(s.mode == Mode::formation_fallback);
  CHECK(s.pose.y_m == 2.0);
  CHECK(s.w_radps == -0.4);
  CHECK(s.battery_v == 11.9);
  CHECK(s.last_error == "i2c: NACK at 0x60");
  CHECK(s.firmware_version == "0.1.0");
  CHECK(s.loop_overruns == 3);
  CHECK(s.echoed.estop == 5);
  CHECK(s.echoed.formation == 1);

  auto no_battery = sample_state();
  no_battery.battery_v.reset();
  CHECK_FALSE(round_trip(no_battery).battery_v.has_value());

  const auto wh = round_trip(Wheels{4, 10.0, 0.2, -0.1});
  CHECK(wh.right_mps == -0.1);
  CHECK_FALSE(wh.left_duty.has_value());  // 1.0 senders: no duties, the world uses the speeds
  Wheels with_duties{4, 10.0, 0.2, -0.1};
  with_duties.left_duty = 0.55;
  with_duties.right_duty = -0.3;
  const auto whd = round_trip(with_duties);
  CHECK(whd.left_duty == 0.55);
  CHECK(whd.right_duty == -0.3);

  FormationCmd f;
  f.seq = 9;
  f.leader_id = 1;
  f.followers = {{2, FormationLaw::l_psi, {1}, {0.3}, 1.3 * jetswarm::kPi - 2 * jetswarm::kPi, BearingFrame::leader, 1},
                 {3, FormationLaw::l_l, {1, 2}, {0.3, 0.3}, 0.0, BearingFrame::world, -1}};
  const auto fd = round_trip(f);
  REQUIRE(fd.followers.size() == 2);
  CHECK(fd.followers[1].law == FormationLaw::l_l);
  CHECK(fd.followers[1].leaders == std::vector<std::uint16_t>{1, 2});
  CHECK(fd.followers[1].side == -1);
  CHECK(fd.followers[1].frame == BearingFrame::world);
  const auto preset = round_trip(FormationCmd{10, 1, "triangle", 0.4, {}});
  CHECK(preset.preset == "triangle");
  CHECK(preset.spacing_m == 0.4);

  const auto g = round_trip(GoalCmd{3, 2.4, 3.4, 0.1});
  CHECK(g.x_m == 2.4);
  const auto path = round_trip(PathCmd{4, {{0, 0}, {1, 1}, {2, 0}}, 0.15});
  CHECK(path.waypoints.size() == 3);
  const auto par = round_trip(ParamsCmd{5, {{"tracking.k1", 2.0}, {"limits.v_max_mps", 0.3}}});
  REQUIRE(par.params.size() == 2);
  CHECK(par.params[1].key == "limits.v_max_mps");
  CHECK(round_trip(EstopCmd{6, {}, {0xE1}}).engaged() == false);
  CHECK(round_trip(EstopCmd{7, {0xE1}, {}}).engaged() == true);

  BrokerStats st{1.0, 2.0, 3, 4, {{"poses", 10, 2000, 30.0, 6000.0}}};
  st.broker_id = "pc1 tcp://0.0.0.0:5556";
  const auto std = round_trip(st);
  CHECK(std.subscribers == 3);
  CHECK(std.topics.at(0).bytes == 2000);
  CHECK(std.broker_id == "pc1 tcp://0.0.0.0:5556");  // 2.2
}

TEST_CASE("decode_message picks the payload by topic and checks the id in the topic") {
  const auto buf = encode(sample_state());
  const auto ok = decode_message(state_topic(7), buf);
  REQUIRE(ok.ok());
  CHECK(std::holds_alternative<RobotState>(ok.value()));

  const auto wrong = decode_message(state_topic(8), buf);
  REQUIRE_FALSE(wrong.ok());
  CHECK(wrong.error().reason == RejectReason::topic_mismatch);

  const auto unknown = decode_message("cmd/dance", buf);
  REQUIRE_FALSE(unknown.ok());
  CHECK(unknown.error().reason == RejectReason::unknown_topic);
  CHECK(topic_of(Message(sample_state())) == "state/7/");
}

TEST_CASE("a leader's stalls (3.1) survive the wire, and a 3.0 state, without them, reads as not stalled") {
  RobotState st = sample_state();
  st.stalled = true;
  st.leader_stalls = 4;
  const auto buf = encode(st);
  const auto back = decode<RobotState>({buf.data(), buf.size()});
  REQUIRE(back.ok());
  CHECK(back.value().stalled);
  CHECK(back.value().leader_stalls == 4);
  // A 3.0 writer knows neither field.
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v30(3, 0);
  const w::Pose2 pose(0.0, 0.0, 0.0);
  fbb.Finish(w::CreateState(fbb, &v30, 7, 1.0, w::Mode_GoingToGoal, &pose));
  const auto old = decode<RobotState>({fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE(old.ok());
  CHECK_FALSE(old.value().stalled);
  CHECK(old.value().leader_stalls == 0);
}

TEST_CASE("a half-written e-stop word (no engaged field, no ids) is refused: it never releases the robots") {
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v(kProtocolMajor, kProtocolMinor);
  w::EstopCmdBuilder b(fbb);
  b.add_protocol(&v);
  b.add_seq(1);
  fbb.Finish(b.Finish());
  const auto d = decode<EstopCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE_FALSE(d.ok());
  CHECK(d.error().message() == "out_of_range: engaged: true with no engage id");
}

// issue 30: a 2.x word names no engage, so a 3.0 reader cannot tell what a 2.x release releases.
TEST_CASE("a 2.x e-stop engage reads as an engage of an id made from its seq, a 2.x release is refused") {
  const auto legacy = [](bool engaged) {
    flatbuffers::FlatBufferBuilder fbb;
    fbb.ForceDefaults(true);
    const w::ProtocolVersion v(2, 2);
    fbb.Finish(w::CreateEstopCmd(fbb, &v, 42, engaged));
    return decode<EstopCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
  };
  const auto engage = legacy(true);
  REQUIRE(engage.ok());
  CHECK(engage->engages == std::vector<EngageId>{legacy_engage_id(42)});
  CHECK(legacy_engage_id(42) != legacy_engage_id(43));
  const auto release = legacy(false);
  REQUIRE_FALSE(release.ok());
  CHECK(release.error().message().find("a 2.x release names no engage") != std::string::npos);
}

TEST_CASE("an e-stop word with an engage id 0, or engaged disagreeing with its ids, is refused") {
  CHECK_FALSE(decode<EstopCmd>(encode(EstopCmd{1, {0}, {}})).ok());
  CHECK_FALSE(decode<EstopCmd>(encode(EstopCmd{1, {}, {7, 0}})).ok());
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v(kProtocolMajor, kProtocolMinor);
  fbb.ForceDefaults(true);
  fbb.Finish(w::CreateEstopCmd(fbb, &v, 1, false, fbb.CreateVector(std::vector<std::uint64_t>{5})));
  const auto d = decode<EstopCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE_FALSE(d.ok());
  CHECK(d.error().message() == "out_of_range: engaged: false with engage ids");
  const auto many = EstopCmd{1, std::vector<EngageId>(kMaxEstopEngages + 1, 3), {}};
  CHECK_FALSE(decode<EstopCmd>(encode(many)).ok());
}

TEST_CASE("a message of another major version is rejected but a newer minor is accepted") {
  for (const std::uint16_t major : {std::uint16_t(kProtocolMajor + 1), std::uint16_t(0)}) {
    flatbuffers::FlatBufferBuilder fbb;
    const w::ProtocolVersion v(major, 0);
    fbb.Finish(w::CreateGoalCmd(fbb, &v, 1, 1.0, 1.0, 0.1));
    const auto d = decode<GoalCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
    REQUIRE_FALSE(d.ok());
    CHECK(d.error().reason == RejectReason::wrong_major_version);
    CHECK(d.error().field == "protocol.major_version");
  }
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v(kProtocolMajor, kProtocolMinor + 5);
  fbb.Finish(w::CreateGoalCmd(fbb, &v, 1, 1.0, 1.0, 0.1));
  CHECK(decode<GoalCmd>({fbb.GetBufferPointer(), fbb.GetSize()}).ok());
}

TEST_CASE("truncated, corrupt, empty or version-less payloads fail verification") {
  const auto buf = encode(sample_state());
  // (Cutting only trailing alignment padding would still verify, and rightly so.)
  for (std::size_t n :
       {std::size_t(0), std::size_t(3), std::size_t(8), buf.size() / 4, buf.size() / 2, 3 * buf.size() / 4}) {
    const auto d = decode<RobotState>(Bytes(buf.data(), n));
    CHECK_MESSAGE(!d.ok(), n);
    if (!d.ok()) CHECK_MESSAGE(d.error().reason == RejectReason::corrupt, n);
  }
  auto bad = buf;
  bad[0] = 0xff;  // root offset far outside the buffer
  bad[1] = 0xff;
  CHECK(decode<RobotState>(bad).error().reason == RejectReason::corrupt);

  // Required `protocol` missing; built by hand because the generated builder asserts on it.
  flatbuffers::FlatBufferBuilder fbb;
  const auto start = fbb.StartTable();
  fbb.AddElement<std::uint64_t>(w::GoalCmd::VT_SEQ, 1, 0);
  fbb.Finish(flatbuffers::Offset<w::GoalCmd>(fbb.EndTable(start)));
  CHECK(decode<GoalCmd>({fbb.GetBufferPointer(), fbb.GetSize()}).error().reason == RejectReason::corrupt);
}

TEST_CASE("a misaligned frame decodes (ZeroMQ small frames live at any address)") {
  const auto buf = encode(sample_poses());
  std::vector<std::uint8_t> shifted(buf.size() + 1);
  std::copy(buf.begin(), buf.end(), shifted.begin() + 1);
  const auto d = decode<Poses>(Bytes(shifted.data() + 1, buf.size()));
  REQUIRE(d.ok());
  CHECK(d->robots.size() == 2);
}

TEST_CASE("NaN and infinity are rejected with the field named") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  auto p = sample_poses();
  p.robots[1].y_m = nan;
  auto e = rejection(p);
  CHECK(e.reason == RejectReason::not_finite);
  CHECK(e.field == "robots[1].y_m");

  auto s = sample_state();
  s.v_mps = inf;
  e = rejection(s);
  CHECK(e.reason == RejectReason::not_finite);
  CHECK(e.field == "v_mps");

  s = sample_state();
  s.battery_v = inf;  // NaN means "no monitor"; infinity is still wrong
  CHECK(rejection(s).field == "battery_v");

  CHECK(rejection(GoalCmd{1, nan, 0, 0.1}).field == "x_m");
  CHECK(rejection(ParamsCmd{1, {{"a", 1.0}, {"b", nan}}}).field == "params[1].value");
  CHECK(rejection(Poses{1, nan, {}}).field == "capture_time_s");
}

TEST_CASE("out-of-range numbers, counts, enums and shapes are rejected with the field named") {
  auto p = sample_poses();
  p.robots[0].quality = 1.5;
  auto e = rejection(p);
  CHECK(e.reason == RejectReason::out_of_range);
  CHECK(e.field == "robots[0].quality");
  CHECK(e.message() == "out_of_range: robots[0].quality: 1.5 not in [0, 1]");

  p = sample_poses();
  p.robots[1].id = 1;
  CHECK(rejection(p).field == "robots[1].id");  // duplicate
  p = sample_poses();
  p.robots[0].x_m = 5000.0;
  CHECK(rejection(p).field == "robots[0].x_m");

  auto s = sample_state();
  s.mode = static_cast<Mode>(200);
  CHECK(rejection(s).field == "mode");
  s = sample_state();
  s.pose_age_s = -1.0;
  CHECK(rejection(s).field == "pose_age_s");
  s = sample_state();
  s.last_error = std::string(2000, 'x');
  CHECK(rejection(s).field == "last_error");

  CHECK(rejection(GoalCmd{1, 0, 0, 0.0}).field == "speed_mps");
  CHECK(rejection(GoalCmd{1, 0, 0, -0.1}).field == "speed_mps");
  CHECK(rejection(PathCmd{1, {}, 0.1}).field == "waypoints");
  CHECK(rejection(Obstacles{0, {{0, 0, 0.0}}}).field == "circles[0].radius_m");
  CHECK(rejection(Wheels{1, 0, 11.0, 0}).field == "left_mps");
  Wheels duty{1, 0, 0.1, 0.1};
  duty.left_duty = 1.5;
  duty.right_duty = 0.5;
  CHECK(rejection(duty).field == "left_duty");
  duty.left_duty = 0.5;
  duty.right_duty.reset();
  CHECK(rejection(duty).field == "right_duty");  // both or neither
  CHECK(rejection(ParamsCmd{1, {{"", 1.0}}}).field == "params[0].key");

  CHECK(rejection(FormationCmd{1, 1, "", 0.0, {}}).field == "preset");  // neither
  CHECK(rejection(FormationCmd{1, 1, "triangle", 0.0, {}}).field == "spacing_m");
  FormationCmd f{1, 1, "", 0, {{2, FormationLaw::l_l, {1}, {0.3}, 0, BearingFrame::leader, 1}}};
  CHECK(rejection(f).field == "followers[0].leaders");
  f.followers[0] = {2, FormationLaw::l_psi, {1}, {-0.3}, 0, BearingFrame::leader, 1};
  CHECK(rejection(f).field == "followers[0].l_m[0]");
  f.followers[0] = {2, FormationLaw::l_psi, {1}, {0.3}, 0, BearingFrame::leader, 0};
  CHECK(rejection(f).field == "followers[0].side");
  f.followers[0] = {2, static_cast<FormationLaw>(7), {1}, {0.3}, 0, BearingFrame::leader, 1};
  CHECK(rejection(f).field == "followers[0].law");
}

TEST_CASE("headings arrive unwrapped by up to one turn and decode wrapped") {
  auto p = sample_poses();
  p.robots[0].heading_rad = 1.5 * jetswarm::kPi;
  CHECK(round_trip(p).robots[0].heading_rad == doctest::Approx(-0.5 * jetswarm::kPi).epsilon(1e-12));
  p.robots[0].heading_rad = 7.0;
  CHECK(rejection(p).field == "robots[0].heading_rad");
}

TEST_CASE("the rejection log counts every reason separately") {
  RejectionLog log("test", std::chrono::hours(1));
  for (int i = 0; i < 5; ++i) log.record("x", {RejectReason::corrupt, "", ""});
  log.record("y", {RejectReason::not_finite, "v_mps", "nan"});
  CHECK(log.count(RejectReason::corrupt) == 5);
  CHECK(log.count(RejectReason::not_finite) == 1);
  CHECK(log.count(RejectReason::out_of_range) == 0);
  CHECK(log.total() == 6);
}

TEST_CASE("group names and members round-trip in commands and states") {
  FormationCmd f;
  f.seq = 7;
  f.leader_id = 4;
  f.preset = "wedge";
  f.spacing_m = 0.3;
  f.group = "blue-2";
  f.members = {5, 6};
  const auto fd = decode<FormationCmd>(encode(f));
  REQUIRE(fd.ok());
  CHECK(fd->group == "blue-2");
  CHECK(fd->members == std::vector<std::uint16_t>{5, 6});
  CHECK(group_members(*fd) == std::vector<std::uint16_t>{4, 5, 6});
  CHECK(decode<GoalCmd>(encode(GoalCmd{1, 1.0, 2.0, 0.1, "red"}))->group == "red");
  CHECK(decode<PathCmd>(encode(PathCmd{1, {{1.0, 1.0}}, 0.1, "red"}))->group == "red");
  CHECK(decode<ParamsCmd>(encode(ParamsCmd{1, {{"k", 1.0}}, "red"}))->group == "red");
  auto s = sample_state();
  s.group = "red";
  CHECK(decode<RobotState>(encode(s))->group == std::optional<std::string>("red"));
  s.group = std::nullopt;  // in no group
  CHECK_FALSE(decode<RobotState>(encode(s))->group.has_value());
  s.group = "";  // the default group: present, empty
  CHECK(decode<RobotState>(encode(s))->group == std::optional<std::string>(""));
}

TEST_CASE("bad group names and members are rejected naming the field") {
  CHECK(rejection(GoalCmd{1, 1.0, 2.0, 0.1, "a b"}).field == "group");
  CHECK(rejection(GoalCmd{1, 1.0, 2.0, 0.1, std::string(33, 'g')}).reason == RejectReason::out_of_range);
  FormationCmd f;
  f.leader_id = 1;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.members = {2, 1};  // the leader again
  CHECK(rejection(f).field == "members[1]");
  FormationCmd custom;
  custom.leader_id = 1;
  custom.followers.push_back({2, FormationLaw::l_psi, {1}, {0.3}, 0.0, BearingFrame::leader, 1});
  custom.members = {3};
  CHECK(rejection(custom).field == "members");
  CHECK_FALSE(refuse_group_name("").has_value());
  CHECK_FALSE(refuse_group_name("Alpha_1-b").has_value());
}

TEST_CASE("a 1.x message still decodes: its commands and states are the default group's") {
  const w::ProtocolVersion v1(1, 1);
  {
    flatbuffers::FlatBufferBuilder fbb;
    fbb.Finish(w::CreateGoalCmd(fbb, &v1, 3, 1.0, 2.0, 0.1));  // 1.1 wrote no group
    const auto d = decode_message(kGoalTopic, {fbb.GetBufferPointer(), fbb.GetSize()});
    REQUIRE(d.ok());
    CHECK(std::get<GoalCmd>(*d).group.empty());
  }
  {
    flatbuffers::FlatBufferBuilder fbb;
    const auto preset = fbb.CreateString("triangle");
    fbb.Finish(w::CreateFormationCmd(fbb, &v1, 3, 1, preset, 0.3));
    const auto d = decode<FormationCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
    REQUIRE(d.ok());
    CHECK(d->group.empty());
    CHECK(group_members(*d).empty());  // a 1.x preset: every robot in poses
  }
  {
    flatbuffers::FlatBufferBuilder fbb;
    const w::Pose2 pose(1.0, 2.0, 0.0);
    fbb.Finish(w::CreateState(fbb, &v1, 2, 1.0, w::Mode_Idle, &pose));
    const auto d = decode<RobotState>({fbb.GetBufferPointer(), fbb.GetSize()});
    REQUIRE(d.ok());
    CHECK(d->group == std::optional<std::string>(""));  // 1.x knew only the default group
  }
}

TEST_CASE("this writer's messages are 3.3, which a 1.x reader refuses with wrong_major_version") {
  const auto buf = encode(GoalCmd{1, 1.0, 2.0, 0.1, "red"});
  const auto* t = flatbuffers::GetRoot<w::GoalCmd>(buf.data());
  CHECK(t->protocol()->major_version() == 3);
  CHECK(t->protocol()->minor_version() == 3);
  // A 1.x reader applies exactly this check (codec.cpp before 2.0: major != 1 is refused); the major this
  // reader does not speak stands in for it here.
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v4(4, 0);
  fbb.Finish(w::CreateGoalCmd(fbb, &v4, 1, 1.0, 1.0, 0.1));
  const auto d = decode<GoalCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE_FALSE(d.ok());
  CHECK(d.error().message() == "wrong_major_version: protocol.major_version: 4, this reader speaks 1.x to 3.x");
}

TEST_CASE(
    "a path's corner radius (3.2): kept, 0 for sharp corners, and a 3.1 path or a negative one is the formation's") {
  PathCmd path{4, {{0, 0}, {1, 1}}, 0.15};
  CHECK_FALSE(decode<PathCmd>(encode(path))->corner_radius_m.has_value());
  path.corner_radius_m = 0.0;
  CHECK(decode<PathCmd>(encode(path))->corner_radius_m == std::optional<double>(0.0));
  path.corner_radius_m = 0.45;
  CHECK(decode<PathCmd>(encode(path))->corner_radius_m == std::optional<double>(0.45));
  path.corner_radius_m = -0.5;
  CHECK_FALSE(decode<PathCmd>(encode(path))->corner_radius_m.has_value());
  path.corner_radius_m = std::nan("");
  CHECK(rejection(path).field == "corner_radius_m");
  path.corner_radius_m = -2.0;
  CHECK(rejection(path).field == "corner_radius_m");

  flatbuffers::FlatBufferBuilder fbb;  // a 3.1 sender wrote no radius
  const w::ProtocolVersion v31(3, 1);
  const std::vector<w::Point2> pts{{0.0, 0.0}, {1.0, 0.0}};
  fbb.Finish(w::CreatePathCmd(fbb, &v31, 2, fbb.CreateVectorOfStructs(pts), 0.1));
  const auto d = decode<PathCmd>({fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE(d.ok());
  CHECK_FALSE(d->corner_radius_m.has_value());
}

namespace {

// n robots in a grid of 0.3 m, values of every kind (lost ones, headings past pi, low quality).
Poses grid_poses(int n) {
  Poses p;
  p.frame_seq = 7;
  p.capture_time_s = 12.5;
  for (int i = 0; i < n; ++i)
    p.robots.push_back({static_cast<std::uint16_t>(100 + i), 0.3 * (i % 10), -0.3 * (i / 10),
                        std::fmod(0.37 * i, 6.0) - 3.0, (i % 7) / 6.0, i % 11 == 3});
  return p;
}

bool same(const RobotPose& a, const RobotPose& b) {
  return a.id == b.id && a.x_m == b.x_m && a.y_m == b.y_m && a.heading_rad == b.heading_rad && a.quality == b.quality &&
         a.lost == b.lost;
}

}  // namespace

TEST_CASE("PosesView reads each entry exactly as decode<Poses> does, at 3, 30 and 100 robots") {
  for (int n : {0, 3, 30, 100}) {
    const auto buf = encode(grid_poses(n));
    const auto full = decode<Poses>(buf);
    REQUIRE(full.ok());
    PosesView view;
    REQUIRE(view.assign(buf).ok());
    CHECK(view.size() == full->robots.size());
    CHECK(view.frame_seq() == full->frame_seq);
    CHECK(view.capture_time_s() == full->capture_time_s);
    for (std::size_t i = 0; i < view.size(); ++i) {
      const auto e = view.pose(i);
      REQUIRE(e.ok());
      CHECK_MESSAGE(same(*e, full->robots[i]), n, " robots, entry ", i);
      CHECK(view.id(i) == full->robots[i].id);
      CHECK(view.lost(i) == full->robots[i].lost);
      CHECK(view.raw_position(i).first == full->robots[i].x_m);
    }
    const auto all = view.decode_all();
    REQUIRE(all.ok());
    CHECK(all->robots.size() == full->robots.size());
  }
}

TEST_CASE("PosesView refuses what decode<Poses> refuses of the whole message: corrupt, version, stamp, duplicates") {
  PosesView view;
  const auto good = encode(grid_poses(30));
  for (std::size_t n : {std::size_t(0), std::size_t(7), good.size() / 2}) {
    const auto r = view.assign(Bytes(good.data(), n));
    REQUIRE_FALSE(r.ok());
    CHECK(r.error().reason == RejectReason::corrupt);
    CHECK(view.size() == 0);
  }
  auto dup = grid_poses(30);
  dup.robots[17].id = dup.robots[4].id;  // far apart in the message: still one message refused
  const auto dup_buf = encode(dup);
  const auto r = view.assign(dup_buf);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message() == decode<Poses>(dup_buf).error().message());  // "... robots[17].id: duplicate id 104"
  auto stamp = grid_poses(3);
  stamp.capture_time_s = -1.0;
  CHECK(view.assign(encode(stamp)).error().field == "capture_time_s");
  // The duplicate check leaves no id marked: the same ids in the next message are no repeat.
  REQUIRE(view.assign(good).ok());
  REQUIRE(view.assign(good).ok());
  // A misaligned frame reads (ZeroMQ small frames live at any address).
  std::vector<std::uint8_t> shifted(good.size() + 1);
  std::copy(good.begin(), good.end(), shifted.begin() + 1);
  REQUIRE(view.assign(Bytes(shifted.data() + 1, good.size())).ok());
  CHECK(view.size() == 30);
}

TEST_CASE("PosesView: a malformed entry is refused when read, with decode<Poses>'s error, the others read") {
  for (auto spoil : {+[](RobotPose& r) { r.heading_rad = std::numeric_limits<double>::quiet_NaN(); },
                     +[](RobotPose& r) { r.quality = 1.5; }, +[](RobotPose& r) { r.x_m = 2000.0; }}) {
    auto p = grid_poses(30);
    spoil(p.robots[12]);
    const auto buf = encode(p);
    const auto full = decode<Poses>(buf);
    REQUIRE_FALSE(full.ok());
    PosesView view;
    REQUIRE(view.assign(buf).ok());  // the message as a whole is sound
    const auto e = view.pose(12);
    REQUIRE_FALSE(e.ok());
    CHECK(e.error().message() == full.error().message());
    CHECK(view.pose(11).ok());
    CHECK(view.pose(13).ok());
    CHECK(view.decode_all().error().message() == full.error().message());
  }
}

TEST_CASE("camera ids (2.1): poses, single poses and obstacles carry theirs, a 2.0 message is camera 0") {
  auto p = sample_poses();
  p.camera_id = 3;
  const auto d = decode<Poses>(encode(p));
  REQUIRE(d);
  CHECK(d->camera_id == 3);
  PosesView view;
  REQUIRE(view.assign(encode(p)));
  CHECK(view.camera_id() == 3);
  const auto sp = decode<SinglePose>(encode(SinglePose{1, 2.0, {4, 1.0, 1.0, 0.0, 1.0, false}, 5}));
  REQUIRE(sp);
  CHECK(sp->camera_id == 5);
  const auto o = decode<Obstacles>(encode(Obstacles{1.0, {{1.0, 2.0, 0.3}}, 7}));
  REQUIRE(o);
  CHECK(o->camera_id == 7);
  // A 2.0 writer knew no camera_id: its frames read as camera 0.
  flatbuffers::FlatBufferBuilder fbb;
  const w::ProtocolVersion v20(2, 0);
  w::PosesBuilder b(fbb);
  b.add_protocol(&v20);
  b.add_capture_time_s(1.0);
  fbb.Finish(b.Finish());
  const auto old = decode<Poses>(Bytes{fbb.GetBufferPointer(), fbb.GetSize()});
  REQUIRE(old);
  CHECK(old->camera_id == 0);
}

TEST_CASE("camera ids (2.1): an id of kMaxCameras or more is out_of_range") {
  auto p = sample_poses();
  p.camera_id = static_cast<std::uint16_t>(kMaxCameras);
  const auto d = decode<Poses>(encode(p));
  REQUIRE_FALSE(d);
  CHECK(d.error().reason == RejectReason::out_of_range);
  CHECK(d.error().field == "camera_id");
  PosesView view;
  CHECK_FALSE(view.assign(encode(p)));
  CHECK_FALSE(decode<Obstacles>(encode(Obstacles{1.0, {}, 64})));
}

// issue 30 item 4a: a valid 10 000-circle list (240 KB) slowed a leader to 1.8 steps a second.
TEST_CASE("an obstacle list of 10 000 circles slowed a leader: more than kMaxObstacles circles is out of range") {
  Obstacles o{1.0, {}, 3};
  for (std::size_t i = 0; i < 10000; ++i) o.circles.push_back({50.0 + 0.01 * static_cast<double>(i), 50.0, 0.1});
  const auto e = rejection(o);
  CHECK(e.reason == RejectReason::out_of_range);
  CHECK(e.field == "circles");
  CHECK(e.message() == "out_of_range: circles: 10000 elements, at most 256");
  o.circles.resize(kMaxObstacles);
  CHECK(decode<Obstacles>(encode(o)).ok());
}

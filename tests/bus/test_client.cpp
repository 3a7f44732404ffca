// Publisher and Subscriber over real ZeroMQ sockets on loopback, linked directly (no broker).
#include <doctest/doctest.h>

#include <memory>
#include <thread>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/test/bus.hpp"

using namespace jetswarm::bus;
using namespace std::chrono_literals;
using jetswarm::test::publish_until_received;

namespace {

struct Link {
  zmq::context_t ctx;
  Subscriber sub{ctx, "tcp://127.0.0.1:*", SocketOptions::bound()};
  Publisher pub{ctx, sub.endpoint()};
};

}  // namespace

TEST_CASE("a subscriber receives typed messages on the topics it subscribed to") {
  Link link;
  link.sub.subscribe(state_topic(1));
  RobotState s;
  s.id = 1;
  s.v_mps = 0.2;
  const auto r = publish_until_received(link.pub, link.sub, s);
  REQUIRE(r);
  CHECK(r->topic == "state/1/");
  const auto* got = std::get_if<RobotState>(&r->message);
  REQUIRE(got);
  CHECK(got->v_mps == 0.2);
}

TEST_CASE("a subscription to state/1/ never delivers state/10/") {
  Link link;
  link.sub.subscribe(state_topic(1));
  RobotState one;
  one.id = 1;
  RobotState ten;
  ten.id = 10;
  REQUIRE(publish_until_received(link.pub, link.sub, one));
  for (int i = 0; i < 50; ++i) link.pub.publish(ten);
  link.pub.publish(one);
  // Everything arrives in order on one connection, so once the final state/1/ is here every
  // state/10/ sent before it would have been too.
  for (;;) {
    const auto r = link.sub.receive(2s);
    REQUIRE(r);
    CHECK(r->topic == "state/1/");
    if (r->topic == "state/1/") break;
  }
  CHECK_FALSE(link.sub.receive(50ms));
}

TEST_CASE("poll_latest drains the backlog and returns only the newest message of each topic") {
  Link link;
  link.sub.subscribe(kPosesTopic);
  link.sub.subscribe(kGoalTopic);
  REQUIRE(publish_until_received(link.pub, link.sub, Poses{0, 0.0, {}}));
  for (std::uint64_t i = 1; i <= 200; ++i) link.pub.publish(Poses{i, static_cast<double>(i), {}});
  link.pub.publish(GoalCmd{5, 1, 1, 0.1});
  link.pub.publish(Poses{201, 201.0, {}});
  std::this_thread::sleep_for(100ms);  // let the backlog arrive
  const auto latest = link.sub.poll_latest(1s);
  REQUIRE(latest.size() == 2);
  const auto* poses = find<Poses>(latest, kPosesTopic);
  REQUIRE(poses);
  CHECK(poses->frame_seq == 201);
  REQUIRE(find<GoalCmd>(latest, kGoalTopic));
  CHECK(find<GoalCmd>(latest, kGoalTopic)->seq == 5);
  CHECK(link.sub.poll_latest(20ms).empty());  // nothing left, and the wait is bounded
}

TEST_CASE("poll_latest kept one formation per topic: two groups' formations in one drain both stay, in arrival order") {
  // The broker replays every group's latched formation back to back; the robot drains them in one go.
  Link link;
  link.sub.subscribe(kCommandPrefix);
  REQUIRE(publish_until_received(link.pub, link.sub, GoalCmd{1, 0, 0, 0.1}));
  auto formation = [](std::uint64_t seq, const std::string& group) {
    FormationCmd f;
    f.seq = seq;
    f.leader_id = 1;
    f.preset = "column";
    f.spacing_m = 0.3;
    f.group = group;
    return f;
  };
  link.pub.publish(formation(1, "b"));  // b's older copy: replaced by its newer one below
  link.pub.publish(formation(2, "a"));
  link.pub.publish(formation(3, "b"));
  link.pub.publish(GoalCmd{4, 1, 1, 0.1, "a"});
  std::this_thread::sleep_for(100ms);
  const auto latest = link.sub.poll_latest(1s);
  std::vector<std::pair<std::string, std::uint64_t>> got;
  for (const auto& e : latest)
    std::visit(
        [&](const auto& c) {
          if constexpr (requires { c.seq; }) got.emplace_back(e.topic + " " + e.group, c.seq);
        },
        e.message);
  CHECK(got == std::vector<std::pair<std::string, std::uint64_t>>{
                   {"cmd/formation a", 2}, {"cmd/formation b", 3}, {"cmd/goal a", 4}});
  // find() by topic gives the newest of any group.
  REQUIRE(find<FormationCmd>(latest, kFormationTopic));
  CHECK(find<FormationCmd>(latest, kFormationTopic)->seq == 3);
}

TEST_CASE("rejected messages are counted per reason and never returned") {
  Link link;
  link.sub.subscribe("");
  REQUIRE(publish_until_received(link.pub, link.sub, GoalCmd{1, 0, 0, 0.1}));
  const std::string garbage = "not a flatbuffer";
  link.pub.publish_raw("cmd/goal", as_bytes(garbage));               // corrupt
  link.pub.publish_raw("cmd/dance", encode(GoalCmd{1, 0, 0, 0.1}));  // unknown topic
  link.pub.publish_raw("cmd/goal", encode(GoalCmd{1, 0, 0, -1.0}));  // out of range
  link.pub.socket().send(zmq::str_buffer("cmd/goal"));               // one frame only
  link.pub.publish(GoalCmd{2, 0, 0, 0.1});
  const auto r = link.sub.receive(2s);
  REQUIRE(r);
  CHECK(std::get<GoalCmd>(r->message).seq == 2);
  CHECK(link.sub.rejections().count(RejectReason::corrupt) == 1);
  CHECK(link.sub.rejections().count(RejectReason::unknown_topic) == 1);
  CHECK(link.sub.rejections().count(RejectReason::out_of_range) == 1);
  CHECK(link.sub.rejections().count(RejectReason::bad_framing) == 1);
}

TEST_CASE("receive returns nothing after its timeout when nobody publishes") {
  zmq::context_t ctx;
  Subscriber sub(ctx, "tcp://127.0.0.1:*", SocketOptions::bound());
  sub.subscribe("");
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_FALSE(sub.receive(50ms));
  const auto waited = std::chrono::steady_clock::now() - t0;
  CHECK(waited >= 45ms);
  CHECK(waited < 1s);
}

TEST_CASE("watch_connections: a batch after a publisher came back is flagged, and none of its messages comes first") {
  zmq::context_t ctx;
  auto pub = std::make_unique<Publisher>(ctx, "tcp://127.0.0.1:*", SocketOptions::bound());
  const std::string endpoint = pub->endpoint();
  Subscriber sub(ctx, endpoint);
  sub.watch_connections();
  sub.subscribe(kEstopTopic);
  // The first connection: made before or after watch_connections(), it is not what this checks.
  REQUIRE(publish_until_received(*pub, sub, EstopCmd{1, {7}, {}}));
  for (int i = 0; i < 5; ++i) (void)sub.poll_latest(10ms);

  // Steady: nothing is flagged.
  for (int i = 0; i < 5; ++i) {
    pub->publish(EstopCmd{2, {7}, {}});
    CHECK_FALSE(sub.poll_latest(50ms).after_connection);
  }

  // The publisher goes and comes back on the same port; every batch up to its first message is looked at.
  pub.reset();
  std::this_thread::sleep_for(50ms);
  pub = std::make_unique<Publisher>(ctx, endpoint, SocketOptions::bound());
  bool flagged = false;
  bool got = false;
  for (int i = 0; i < 200 && !got; ++i) {
    pub->publish(EstopCmd{3, {8}, {}});
    const Latest batch = sub.poll_latest(20ms);
    flagged = flagged || batch.after_connection;
    got = find<EstopCmd>(batch, kEstopTopic) != nullptr;
  }
  REQUIRE(got);
  CHECK(flagged);  // at that batch or before: the robot stopped before it read anything the new one sent
}

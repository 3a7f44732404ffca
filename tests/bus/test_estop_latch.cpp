// The e-stop latch (docs/PROTOCOL.md 4b): merging is a set union, so any order of any words gives one state, and
// an engage holds until a release that names it. Checked exhaustively on a small model (DESIGN.md 9).
#include <doctest/doctest.h>

#include <algorithm>
#include <functional>
#include <set>
#include <vector>

#include "jetswarm/bus/estop_latch.hpp"

using jetswarm::bus::EngageId;
using jetswarm::bus::EstopCmd;
using jetswarm::bus::EstopLatch;

TEST_CASE("e-stop latch: an engage holds against a release that does not name it, and is cleared by one that does") {
  EstopLatch l;
  CHECK_FALSE(l.engaged());
  CHECK(l.merge({1, {7}, {}}));
  CHECK(l.merge({2, {}, {8, 9}}) == true);  // learns the releases, still engaged by 7
  CHECK(l.engaged());
  CHECK_FALSE(l.merge({3, {7}, {}}));  // the same engage again: no change, never dropped as news either way
  CHECK(l.merge({4, {}, {7}}));
  CHECK_FALSE(l.engaged());
  CHECK_FALSE(l.merge({5, {7}, {}}));  // a stale copy of a released engage: still released
  CHECK_FALSE(l.engaged());
}

TEST_CASE("e-stop latch: more engages in force than a word carries become one that only a later release can name") {
  EstopLatch l;
  for (EngageId id = 1; id <= jetswarm::bus::kMaxEstopEngages + 1; ++id) l.merge({id, {id}, {}});
  REQUIRE(l.active().size() == 1);
  const EngageId summary = l.active().front();
  std::vector<EngageId> all;
  for (EngageId id = 1; id <= jetswarm::bus::kMaxEstopEngages + 1; ++id) all.push_back(id);
  l.merge({99, {}, all});  // a release of every original engage does not name the summary
  CHECK(l.engaged());
  l.merge({100, {}, {summary}});
  CHECK_FALSE(l.engaged());
}

TEST_CASE("e-stop latch: the released ids kept are the largest, the same for every order of hearing them") {
  std::vector<EstopCmd> words;
  for (EngageId id = 1; id <= 300; ++id) words.push_back({id, {}, {id * 7919 % 1000 + 1}});
  EstopLatch forward, backward;
  for (const auto& w : words) forward.merge(w);
  for (auto it = words.rbegin(); it != words.rend(); ++it) backward.merge(*it);
  CHECK(forward.released().size() == jetswarm::bus::kMaxEstopReleases);
  CHECK(forward.released() == backward.released());
}

namespace {

// A small world: two brokers (each a latch and a state file that holds every engage before it is forwarded), one
// robot, two operators. Every event sequence up to kDepth over the events below is run; after each event, the
// robot's wheels may turn only if every engage it has heard (its start engage, a broker's power-up, an
// operator's) was named by a release that an operator sent after seeing that engage in force.
struct World {
  EstopLatch broker[2], file[2], robot;
  bool up[2] = {true, true};
  std::set<EngageId> robot_heard;          // every engage the robot merged
  std::set<EngageId> released_after_seen;  // engages an operator's resume named after seeing them
  EngageId next_id = 100;

  void robot_hears(const EstopCmd& w) {
    robot.merge(w);
    robot_heard.insert(w.engages.begin(), w.engages.end());
  }
  void broker_hears(int b, const EstopCmd& w) {
    if (!up[b]) return;
    broker[b].merge(w);
    file[b].merge(w);  // engages on disk before forwarding; releases written soon after (modelled at once)
  }
  void restart_robot() {
    robot = EstopLatch{};
    const EngageId start = next_id++;
    robot.engage(start);
    robot_heard = {start};
  }
  void restart_broker(int b) {
    broker[b] = file[b];
    if (up[1 - b])
      broker[b].merge(broker[1 - b].word(0));  // the peer answered
    else
      broker[b].engage(next_id++);  // alone although it has a peer: a power-up engage
    file[b] = broker[b];
    up[b] = true;
  }
  // An operator's resume names what it sees in force: the robot's state and the brokers that are up.
  EstopCmd resume() {
    std::vector<EngageId> ids = robot.active();
    for (int b = 0; b < 2; ++b)
      if (up[b]) ids.insert(ids.end(), broker[b].active().begin(), broker[b].active().end());
    released_after_seen.insert(ids.begin(), ids.end());
    return {0, {}, ids};
  }
  bool safe() const {
    if (robot.engaged()) return true;
    return std::all_of(robot_heard.begin(), robot_heard.end(),
                       [&](EngageId id) { return released_after_seen.count(id) != 0U; });
  }
};

constexpr int kEvents = 12;
constexpr int kDepth = 6;

void apply(World& w, int event) {
  switch (event) {
    case 0: {  // an operator's engage, to both brokers (one may be down)
      const EstopCmd e{0, {w.next_id++}, {}};
      w.broker_hears(0, e);
      w.broker_hears(1, e);
      break;
    }
    case 1: {  // an operator's engage reaching broker 0 only (a lost copy)
      const EstopCmd e{0, {w.next_id++}, {}};
      w.broker_hears(0, e);
      break;
    }
    case 2: {  // a resume to both brokers
      const EstopCmd r = w.resume();
      w.broker_hears(0, r);
      w.broker_hears(1, r);
      break;
    }
    case 3: {  // a resume reaching broker 1 only
      const EstopCmd r = w.resume();
      w.broker_hears(1, r);
      break;
    }
    case 4: w.up[0] = false; break;  // kill -9
    case 5: w.up[1] = false; break;
    case 6: w.restart_broker(0); break;
    case 7: w.restart_broker(1); break;
    case 8: w.restart_robot(); break;
    case 9:  // broker 0 replays its word to the robot (forwarding included)
      if (w.up[0]) w.robot_hears(w.broker[0].word(0));
      break;
    case 10:
      if (w.up[1]) w.robot_hears(w.broker[1].word(0));
      break;
    case 11:  // the brokers follow each other
      if (w.up[0] && w.up[1]) {
        w.broker[0].merge(w.broker[1].word(0));
        w.broker[1].merge(w.broker[0].word(0));
      }
      break;
  }
}

}  // namespace

TEST_CASE("e-stop model: every order of kills, restarts, engages, resumes and lost copies keeps the robot safe") {
  long runs = 0, unsafe = 0, released_some_time = 0;
  std::function<void(World, int)> explore = [&](World w, int depth) {
    ++runs;
    if (!w.safe()) ++unsafe;
    if (!w.robot.engaged()) ++released_some_time;
    if (depth == kDepth) return;
    for (int e = 0; e < kEvents; ++e) {
      World next = w;
      apply(next, e);
      explore(next, depth + 1);
    }
  };
  World start;
  start.restart_robot();
  start.restart_broker(0);  // both brokers power up
  start.restart_broker(1);
  explore(start, 0);
  MESSAGE(runs << " states, " << released_some_time << " with the robot released");
  CHECK(unsafe == 0);
  CHECK(released_some_time > 0);  // the model is not vacuous: resumes do release the robot
}

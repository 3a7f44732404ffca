// jetswarm::command_delivery: a command is republished until every expected robot echoes its seq,
// what each robot said is kept, and a sender that does not know the robots yet discovers them.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include "jetswarm/delivery/tracker.hpp"

using namespace jetswarm;
using namespace jetswarm::delivery;
using nlohmann::json;

namespace {

// A robot in the default group (as every robot was before groups).
bus::RobotState state(int id, std::optional<std::string> group = "") {
  bus::RobotState s;
  s.id = static_cast<std::uint16_t>(id);
  s.group = std::move(group);
  return s;
}

}  // namespace

TEST_CASE("each command topic's echoed seq is read from its own field of the state") {
  bus::RobotState s;
  s.echoed = {.formation = 1, .goal = 2, .path = 3, .params = 4, .estop = 5};
  CHECK(echoed_seq(s, bus::kFormationTopic) == 1);
  CHECK(echoed_seq(s, bus::kGoalTopic) == 2);
  CHECK(echoed_seq(s, bus::kPathTopic) == 3);
  CHECK(echoed_seq(s, bus::kParamsTopic) == 4);
  CHECK(echoed_seq(s, bus::kEstopTopic) == 5);
}

TEST_CASE("commands are repeated until every expected robot echoes the seq") {
  CommandOptions o;
  o.repeat_every_s = 0.5;
  o.timeout_s = 5.0;
  CommandTracker t(o);
  const auto sub = t.submit(bus::GoalCmd{0, 1.0, 2.0, 0.1}, {1, 2}, 0.0);
  CHECK(sub.topic == "cmd/goal");
  CHECK(sub.seq > 0);
  auto first = t.due(0.0);
  REQUIRE(first.size() == 1);
  CHECK(std::get<bus::GoalCmd>(first[0]).seq == sub.seq);
  CHECK(t.due(0.2).empty());      // not yet time to repeat
  CHECK(t.due(0.6).size() == 1);  // repeated
  auto s1 = state(1);
  s1.echoed.goal = sub.seq;
  t.on_state(s1);
  CHECK(t.status(sub.seq) == CommandStatus::pending);
  auto s2 = state(2);
  s2.last_error = "cmd/goal refused";
  t.on_state(s2);
  const json report = json::parse(t.report_json(1.0));
  CHECK(report[0]["robots"][1]["error"] == "cmd/goal refused");
  CHECK(report[0]["group"] == "");  // the default group's goal: the page shows whose command it is
  s2.echoed.goal = sub.seq;
  t.on_state(s2);
  CHECK(t.status(sub.seq) == CommandStatus::confirmed);
  CHECK(t.due(2.0).empty());  // confirmed: no more repeats
  CHECK(t.published() == 2);
}

TEST_CASE("a new command supersedes a pending one on its topic, an unconfirmed one times out") {
  CommandTracker t;
  const auto stop = t.submit(bus::EstopCmd{0, {0xE1}, {}}, {1}, 0.0);
  const auto go = t.submit(bus::EstopCmd{0, {}, {0xE1}}, {1}, 0.1);
  CHECK(go.seq > stop.seq);  // robots take any new seq, but it also counts up
  CHECK(t.status(stop.seq) == CommandStatus::superseded);
  const auto due = t.due(0.1);
  REQUIRE(due.size() == 1);  // only the resume goes out: repeating the stop would undo it
  CHECK_FALSE(std::get<bus::EstopCmd>(due[0]).engaged());
  CHECK(t.due(10.0).empty());
  CHECK(t.status(go.seq) == CommandStatus::timed_out);
  const auto nobody = t.submit(bus::GoalCmd{0, 1, 1, 0.1}, {}, 20.0);
  CHECK(t.due(20.0).size() == 1);
  t.due(30.0);
  CHECK(t.status(nobody.seq) == CommandStatus::no_robots);
}

TEST_CASE("an e-stop is repeated at its own, faster rate") {
  CommandOptions o;
  o.repeat_every_s = 0.5;
  o.estop_repeat_every_s = 0.1;
  CommandTracker t(o);
  t.submit(bus::EstopCmd{0, {0xE1}, {}}, {1}, 0.0);
  CHECK(t.due(0.0).size() == 1);
  CHECK(t.due(0.05).empty());
  CHECK(t.due(0.1).size() == 1);  // a goal would wait until 0.5 s
}

TEST_CASE("while discovering, every robot heard is expected and nothing is confirmed before discovery ends") {
  CommandTracker t;
  const auto sub = t.submit(bus::GoalCmd{0, 1, 1, 0.1}, {}, 0.0, 1.0);
  CHECK(t.due(0.0).size() == 1);  // the first copy goes out at once, before the robots are known
  auto s1 = state(1);
  s1.echoed.goal = sub.seq;
  t.on_state(s1);
  CHECK(t.status(sub.seq) == CommandStatus::pending);  // robot 2 may still be heard
  auto s2 = state(2);
  s2.last_error = "busy";
  t.on_state(s2);
  t.due(1.0);  // discovery ends
  auto r = t.report(sub.seq);
  REQUIRE(r.has_value());
  CHECK(r->expected == std::vector<int>{1, 2});
  CHECK(r->confirmed == std::set<int>{1});
  CHECK(r->last_error.at(2) == "busy");
  CHECK(t.report(sub.seq)->status == CommandStatus::pending);
  t.on_state(state(3));  // after discovery: not expected
  CHECK(t.report(sub.seq)->expected == std::vector<int>{1, 2});
  s2.echoed.goal = sub.seq;
  t.on_state(s2);
  CHECK(t.status(sub.seq) == CommandStatus::confirmed);
}

TEST_CASE("a discovered command every robot confirmed during discovery is confirmed when discovery ends") {
  CommandTracker t;
  const auto sub = t.submit(bus::EstopCmd{0, {0xE1}, {}}, {}, 0.0, 1.0);
  CHECK(t.due(0.0).size() == 1);
  auto s1 = state(1);
  s1.echoed.estop = sub.seq;
  t.on_state(s1);
  CHECK(t.status(sub.seq) == CommandStatus::pending);
  CHECK(t.due(1.0).empty());  // confirmed, not repeated
  CHECK(t.status(sub.seq) == CommandStatus::confirmed);
}

TEST_CASE("a report says which expected robots were heard at all") {
  CommandTracker t;
  const auto sub = t.submit(bus::GoalCmd{0, 1, 1, 0.1}, {1, 2}, 0.0);
  t.on_state(state(2));
  const auto r = t.report(sub.seq);
  REQUIRE(r.has_value());
  CHECK(r->heard == std::set<int>{2});
  CHECK(r->confirmed.empty());
  CHECK_FALSE(t.report(sub.seq + 1).has_value());
}

TEST_CASE("groups: a group's goal discovers only that group's robots, and supersedes only that group's goal") {
  CommandTracker t;
  const auto red = t.submit(bus::GoalCmd{0, 1, 1, 0.1, "red"}, {}, 0.0, 1.0);
  const auto blue = t.submit(bus::GoalCmd{0, 2, 2, 0.1, "blue"}, {}, 0.0, 1.0);
  CHECK(t.status(red.seq) == CommandStatus::pending);  // not superseded: another group's
  t.on_state(state(1, "red"));
  t.on_state(state(2, "blue"));
  t.on_state(state(3, std::nullopt));  // in no group: confirms no goal
  t.on_state(state(4));                // the default group
  t.due(1.0);
  CHECK(t.report(red.seq)->expected == std::vector<int>{1});
  CHECK(t.report(blue.seq)->expected == std::vector<int>{2});
  const auto red2 = t.submit(bus::GoalCmd{0, 3, 3, 0.1, "red"}, {1}, 1.0);
  CHECK(t.status(red.seq) == CommandStatus::superseded);
  CHECK(t.status(blue.seq) == CommandStatus::pending);
  CHECK(t.status(red2.seq) == CommandStatus::pending);
  // A formation defines its group: every robot heard may be in it; the e-stop is everyone's.
  CHECK(discovers(bus::FormationCmd{}, state(3, std::nullopt)));
  CHECK(discovers(bus::EstopCmd{}, state(3, std::nullopt)));
  CHECK_FALSE(discovers(bus::ParamsCmd{0, {}, "red"}, state(2, "blue")));
}

TEST_CASE("issue 34: a report quotes a robot's refusal of this command, never an earlier one of another command") {
  CommandOptions o;
  o.timeout_s = 5.0;
  CommandTracker t(o);
  const auto goal = t.submit(bus::GoalCmd{0, 1.0, 2.0, 0.1}, {1}, 0.0);
  auto s = state(1);
  // A formation refused long before, and a fault that is not a command's: only the fault may explain the goal.
  s.last_error = "cmd/formation 3 refused: preset 'wedge' needs 2 followers; I2C write to 0x60 failed";
  t.on_state(s);
  CHECK(t.report(goal.seq)->last_error.at(1) == "I2C write to 0x60 failed");
  s.last_error = "cmd/formation 3 refused: preset 'wedge' needs 2 followers";
  t.on_state(s);
  CHECK_FALSE(t.report(goal.seq)->last_error.contains(1));  // "did not echo", not the formation's refusal
  s.last_error = "cmd/goal " + std::to_string(goal.seq) + " refused: outside the floor";
  t.on_state(s);
  CHECK(t.report(goal.seq)->last_error.at(1) == s.last_error);  // its own refusal is quoted
}

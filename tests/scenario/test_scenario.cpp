// jetswarm::scenario: a scenario file as the operator's commands (what `swarmctl formation --scenario`
// and `swarmctl goal --scenario` send), without the simulator.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <numbers>

#include "jetswarm/sim/scenario_commands.hpp"
#include "jetswarm/test/scenario_text.hpp"

using namespace jetswarm;
using namespace jetswarm::sim;

namespace {

// A third robot 0.3 m to the left of robot 2, for the formations of three.
const std::string kRobots = std::string(test::kTwoRobotsScenario) + R"([[robots]]
id = 3
start = [-0.3, 0.3, 0]
)";

const std::string kGoalLeader = R"(
[leader]
id = 1
task = "goal"
goal_m = [1.5, -2]
speed_mps = 0.05
)";

}  // namespace

TEST_CASE("a custom formation becomes one follower spec per follower, with its law, leaders and distances") {
  const Scenario sc = parse_scenario(kRobots + kGoalLeader + R"(
[formation]
[[formation.followers]]
id = 2
law = "lpsi"
leader = 1
l_m = 0.3
psi_deg = 180
frame = "world"
[[formation.followers]]
id = 3
law = "ll"
leaders = [1, 2]
l_m = [0.3, 0.25]
side = "right"
)",
                                     "custom.toml");
  const bus::FormationCmd cmd = formation_command(sc.groups.at(0));
  CHECK(cmd.seq == 0);
  CHECK(cmd.leader_id == 1);
  CHECK(cmd.preset.empty());
  REQUIRE(cmd.followers.size() == 2);
  const auto& lpsi = cmd.followers[0];
  CHECK(lpsi.id == 2);
  CHECK(lpsi.law == bus::FormationLaw::l_psi);
  CHECK(lpsi.leaders == std::vector<std::uint16_t>{1});
  CHECK(lpsi.l_m == std::vector<double>{0.3});
  CHECK(std::abs(lpsi.psi_rad) == doctest::Approx(std::numbers::pi));  // 180 deg wraps to +-pi
  CHECK(lpsi.frame == bus::BearingFrame::world);
  const auto& ll = cmd.followers[1];
  CHECK(ll.id == 3);
  CHECK(ll.law == bus::FormationLaw::l_l);
  CHECK(ll.leaders == std::vector<std::uint16_t>{1, 2});
  CHECK(ll.l_m == std::vector<double>{0.3, 0.25});
  CHECK(ll.side == -1);  // right
}

TEST_CASE("a preset formation is sent as the followers it expands to, in the leader's frame") {
  const Scenario sc =
      parse_scenario(kRobots + kGoalLeader + "[formation]\npreset = \"column\"\nspacing_m = 0.3\n", "preset.toml");
  const bus::FormationCmd cmd = formation_command(sc.groups.at(0));
  CHECK(cmd.leader_id == 1);
  CHECK(cmd.followers.size() == 2);
  for (const auto& f : cmd.followers) CHECK(f.frame == bus::BearingFrame::leader);
}

TEST_CASE("a leader without followers is a column of one") {
  const Scenario sc = parse_scenario(R"(
duration_s = 10
[[robots]]
id = 4
start = [0, 0, 0]
[leader]
id = 4
task = "goal"
goal_m = [1, 0]
speed_mps = 0.1
)",
                                     "alone.toml");
  const bus::FormationCmd cmd = formation_command(sc.groups.at(0));
  CHECK(cmd.leader_id == 4);
  CHECK(cmd.preset == "column");
  CHECK(cmd.spacing_m == doctest::Approx(0.3));
  CHECK(cmd.followers.empty());
}

TEST_CASE("a goal task becomes a goal command with its point and speed, any other task none") {
  const Scenario goal = parse_scenario(kRobots + kGoalLeader, "goal.toml");
  const auto cmd = goal_command(goal.groups.at(0));
  REQUIRE(cmd.has_value());
  CHECK(cmd->seq == 0);
  CHECK(cmd->x_m == doctest::Approx(1.5));
  CHECK(cmd->y_m == doctest::Approx(-2.0));
  CHECK(cmd->speed_mps == doctest::Approx(0.05));
  const Scenario line = load_scenario(JETSWARM_SOURCE_DIR "/scenarios/paper_a_single_tracking.toml");
  CHECK_FALSE(goal_command(line.groups.at(0)).has_value());
}

TEST_CASE("[[groups]] become one formation and goal command per group, each under its group's name") {
  const Scenario sc = load_scenario(std::string(JETSWARM_SOURCE_DIR) + "/scenarios/system_two_groups.toml");
  REQUIRE(sc.groups.size() == 2);
  const auto red = formation_command(sc.groups[0]);
  const auto blue = formation_command(sc.groups[1]);
  CHECK(red.group == "red");
  CHECK(blue.group == "blue");
  CHECK(bus::group_members(red) == std::vector<std::uint16_t>{1, 2, 3});
  CHECK(bus::group_members(blue) == std::vector<std::uint16_t>{4, 5, 6});
  CHECK(goal_command(sc.groups[1])->group == "blue");
  // A file without [[groups]] is the default group's, as before groups had names.
  const Scenario one = parse_scenario(kRobots + kGoalLeader, "one.toml");
  CHECK(formation_command(one.groups.at(0)).group.empty());
  CHECK(goal_command(one.groups.at(0))->group.empty());
}

TEST_CASE("[[groups]] without a name are group0, group1 and so on, and a name that is not a group name is refused") {
  const std::string two = kRobots + R"(
[[groups]]
[groups.leader]
id = 1
task = "goal"
goal_m = [1, 1]
speed_mps = 0.1
[[groups]]
name = "NAME"
[groups.leader]
id = 2
task = "goal"
goal_m = [1, 1]
speed_mps = 0.1
)";
  const Scenario sc = parse_scenario(std::string(two).replace(two.find("NAME"), 4, "b"), "two.toml");
  CHECK(sc.groups.at(0).name == "group0");
  CHECK(sc.groups.at(1).name == "b");
  CHECK_THROWS_WITH_AS(parse_scenario(std::string(two).replace(two.find("NAME"), 4, "a b"), "bad.toml"),
                       doctest::Contains("name"), std::exception);
  CHECK_THROWS_WITH_AS(parse_scenario(std::string(two).replace(two.find("NAME"), 4, "group0"), "dup.toml"),
                       doctest::Contains("names two groups"), std::exception);
}

// bus::FormationCmd <-> control::Formation: the one translation the robot, the operator's tools and
// the scenario share.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "jetswarm/model/formation_command.hpp"

using namespace jetswarm;

namespace {

bus::FollowerSpec lpsi(int id, int leader, double l_m, double psi_rad) {
  bus::FollowerSpec s;
  s.id = static_cast<std::uint16_t>(id);
  s.law = bus::FormationLaw::l_psi;
  s.leaders = {static_cast<std::uint16_t>(leader)};
  s.l_m = {l_m};
  s.psi_rad = psi_rad;
  return s;
}

bus::FormationCmd preset(int leader, const char* name) {
  bus::FormationCmd cmd;
  cmd.leader_id = static_cast<std::uint16_t>(leader);
  cmd.preset = name;
  cmd.spacing_m = 0.3;
  return cmd;
}

}  // namespace

TEST_CASE("a preset is laid over the leader first, then the other robots in their order") {
  const std::array<int, 4> robots{1, 2, 3, 4};
  CHECK(model::preset_members(3, robots) == std::vector<int>{3, 1, 2, 4});
  const auto f = model::to_formation(preset(3, "column"), robots, 0.05);
  REQUIRE(f.ok());
  CHECK(f->leader_id == 3);
  REQUIRE(f->followers.size() == 3);
  CHECK(f->followers[0].id == 1);
  CHECK(f->followers[0].leaders() == std::vector<int>{3});  // the column chains each robot to the one ahead
}

TEST_CASE("a preset that does not apply is refused with the control library's reason") {
  const std::array<int, 4> robots{1, 2, 3, 4};
  const auto f = model::to_formation(preset(1, "triangle"), robots, 0.05);
  REQUIRE_FALSE(f.ok());
  CHECK(f.error().message.find("exactly 3 robots") != std::string::npos);
}

TEST_CASE("explicit followers: psi is wrapped, and a law with the wrong number of leaders names the follower") {
  const std::array<int, 3> robots{1, 2, 3};
  bus::FormationCmd cmd;
  cmd.leader_id = 1;
  cmd.followers = {lpsi(2, 1, 0.3, 3.0 * M_PI)};
  const auto f = model::to_formation(cmd, robots, 0.05);
  REQUIRE(f.ok());
  const auto& law = std::get<control::LPsiSpec>(f->followers[0].law);
  CHECK(law.psi_rad == doctest::Approx(M_PI));
  CHECK(law.l_m == doctest::Approx(0.3));

  cmd.followers[0].leaders = {1, 3};  // two leaders for an l-psi follower
  const auto bad = model::to_formation(cmd, robots, 0.05);
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.error().message == "follower 2: l-psi needs one leader and one l");
}

TEST_CASE("a formation sent as a command comes back as the same formation") {
  control::Formation f;
  f.leader_id = 1;
  f.followers.push_back({2, control::LPsiSpec{1, 0.3, 2.4, control::BearingFrame::World}});
  f.followers.push_back({3, control::LLSpec{1, 2, 0.3, 0.4, -1}});
  const auto cmd = model::to_command(f);
  CHECK(cmd.leader_id == 1);
  CHECK(cmd.preset.empty());
  const std::array<int, 3> robots{1, 2, 3};
  const auto back = model::to_formation(cmd, robots, 0.05);
  REQUIRE(back.ok());
  REQUIRE(back->followers.size() == 2);
  const auto& lp = std::get<control::LPsiSpec>(back->followers[0].law);
  CHECK(lp.leader == 1);
  CHECK(lp.psi_rad == doctest::Approx(2.4));
  CHECK(lp.frame == control::BearingFrame::World);
  const auto& ll = std::get<control::LLSpec>(back->followers[1].law);
  CHECK(ll.leader_j == 2);
  CHECK(ll.l_jk_m == doctest::Approx(0.4));
  CHECK(ll.side == -1);
}

TEST_CASE("set points: each follower placed by its law from its leaders' set points, with the leader's heading") {
  control::Formation f;
  f.leader_id = 1;
  // Robot 2 0.3 m behind the leader (offset point to axle centre); robot 3 l-l to 1 and 2, on the left;
  // robot 4 follows robot 9, which the formation does not place.
  f.followers.push_back({2, control::LPsiSpec{1, 0.3, std::numbers::pi, control::BearingFrame::Leader}});
  f.followers.push_back({3, control::LLSpec{1, 2, 0.3, 0.3, 1}});
  f.followers.push_back({4, control::LPsiSpec{9, 0.3, 0.0, control::BearingFrame::Leader}});
  const double d = 0.05;
  const Pose2 leader{1.0, 2.0, std::numbers::pi / 2.0};  // facing +y
  const auto points = model::set_points(f, leader, d);
  REQUIRE(points.size() == 2);
  // Behind a leader facing +y is -y: the offset point 0.3 m below, the axle centre d further.
  CHECK(points[0].id == 2);
  CHECK(points[0].axle_m.x() == doctest::Approx(1.0));
  CHECK(points[0].axle_m.y() == doctest::Approx(2.0 - 0.3 - d));
  CHECK(points[0].set_m == std::vector<double>{0.3});
  // Robot 3's offset point is 0.3 m from both leaders' axle centres.
  CHECK(points[1].id == 3);
  CHECK(points[1].leaders == std::vector<int>{1, 2});
  const Vec2 offset3 = points[1].axle_m + d * unit(leader.heading_rad);
  CHECK((offset3 - leader.position()).norm() == doctest::Approx(0.3));
  CHECK((offset3 - points[0].axle_m).norm() == doctest::Approx(0.3));
  CHECK(points[1].set_m == std::vector<double>{0.3, 0.3});
}

// swarm-sim world writes its robots' configs with the robot's own writer: every robot-side setting of a
// scenario reaches the swarm-fw processes (issue 17: the limit cycle, the arena and the tracking gains
// were dropped by a hand-written writer).
#include <doctest/doctest.h>

#include <string>

#include "jetswarm/fw/run_config.hpp"
#include "jetswarm/sim/scenario.hpp"
#include "jetswarm/sim/world.hpp"

using namespace jetswarm;

TEST_CASE("a scenario's robot, leader, formation and safety settings are what its world's robots read") {
  const std::string path = std::string(JETSWARM_SOURCE_DIR) + "/scenarios/paper_d_swarm_obstacle.toml";
  sim::Scenario sc = sim::load_scenario(path);
  // Away from every default, as a scenario may set them.
  sc.leader_params.avoidance.k_mu = 0.75;
  sc.leader_params.avoidance.reentry_margin_m = 0.11;
  sc.leader_params.avoidance.use_formation_footprint = false;
  sc.leader_params.tracking.k2_per_m2 = 55.0;
  sc.leader_params.goal.tolerance_m = 0.035;
  sc.formation_gains.ll_switch_below = 0.25;
  sc.robot.safety.arena = control::Arena{{0.0, 0.0}, {5.0, 4.0}};
  sc.robot.safety.range_m = 1.5;
  const fw::RunConfig rc = fw::parse_run_config(
      sim::robot_config_toml(sc, sc.robots.at(1).id, "tcp://127.0.0.1:1", "tcp://127.0.0.1:2"), "robot.toml");
  CHECK(rc.app.id == sc.robots.at(1).id);
  CHECK(rc.board.kind == fw::BoardKind::sim);
  CHECK(rc.frontend == "tcp://127.0.0.1:1");
  CHECK(rc.control_rate_hz == sc.timing.control_rate_hz);
  CHECK(rc.app.leader.avoidance.k_mu == 0.75);
  CHECK(rc.app.leader.avoidance.reentry_margin_m == 0.11);
  CHECK_FALSE(rc.app.leader.avoidance.use_formation_footprint);
  CHECK(rc.app.leader.avoidance.robot_radius_m == sc.leader_params.avoidance.robot_radius_m);
  CHECK(rc.app.leader.tracking.k2_per_m2 == 55.0);
  CHECK(rc.app.leader.goal.tolerance_m == 0.035);
  CHECK(rc.app.gains.ll_switch_below == 0.25);
  CHECK(rc.app.gains.ki_l_per_s2 == sc.formation_gains.ki_l_per_s2);
  CHECK(rc.app.robot.half_separation_m == sc.robot.half_separation_m);
  CHECK(rc.app.robot.safety.enabled == sc.robot.safety.enabled);
  CHECK(rc.app.robot.safety.body_radius_m == sc.body_radius_m);
  CHECK(rc.app.robot.safety.safety_distance_m == sc.robot.safety.safety_distance_m);
  CHECK(rc.app.robot.safety.range_m == 1.5);
  REQUIRE(rc.app.robot.safety.arena.has_value());
  CHECK(rc.app.robot.safety.arena->max_m.y() == 4.0);
}

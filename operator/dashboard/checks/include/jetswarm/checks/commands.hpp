// The operator's commands checked before they are published: one set of rules for every operator
// tool (swarm-dashboard's request bodies, swarmctl's arguments). Everything a robot would refuse,
// and everything the operator most likely did not mean, is refused here with a message naming the
// field, so that nothing malformed is ever published. Gains come from jetswarm::model's table.
#pragma once

#include <optional>
#include <span>
#include <string>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::checks {

/// Why a command is refused: 400 malformed (a missing or mistyped part), 422 a value out of bounds
/// or a formation that does not apply. The same codes the dashboard answers with.
struct Refusal {
  int status = 400;
  std::string message;
};
using Refused = std::optional<Refusal>;  // nullopt: the command may go out

/// Bounds on what an operator may send (tighter than the protocol's: a lab floor, a JetBot).
struct Limits {
  double max_coordinate_m = 1000.0;  // |x|, |y| of goals and waypoints (docs/PROTOCOL.md)
  double max_speed_mps = 1.0;        // cruise speed of goal and path
  double max_spacing_m = 5.0;        // preset spacing and explicit separations
  std::size_t max_waypoints = 1000;
  double offset_d_m = 0.05;  // the robots' offset point (firmware's offset_d_m), for the preset check
};

/// `field` = v within [lo, hi] (open at lo when lo_open) and finite, or a 422 naming it.
Refused in_range(const std::string& field, double v, double lo, double hi, bool lo_open = false);

Refused check_goal(const bus::GoalCmd& cmd, const Limits& limits);
Refused check_path(const bus::PathCmd& cmd, const Limits& limits);
/// Every key in jetswarm::model's live-parameter table, every value within its bounds.
Refused check_params(const bus::ParamsCmd& cmd);
/// `known_robots`: ids heard on the bus; every id in the command must be one of them. A preset is
/// expanded as the firmware does (the leader, then the others by id) and must apply to them.
Refused check_formation(const bus::FormationCmd& cmd, std::span<const int> known_robots, const Limits& limits);

}  // namespace jetswarm::checks

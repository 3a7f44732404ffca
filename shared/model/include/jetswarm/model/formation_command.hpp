// A formation as it crosses the bus: bus::FormationCmd <-> control::Formation, written once for the
// robot (what it runs), the operator's tools (what they check and draw) and the scenario (what it sends).
#pragma once

#include <span>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/control/formation.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::model {

/// The robots a preset is laid over: the leader first, then every other robot of `robots` in order.
std::vector<int> preset_members(int leader_id, std::span<const int> robots);

/// The formation a robot runs for `cmd`: a preset expanded over preset_members(leader, robots), or the
/// explicit followers (psi wrapped to (-pi, pi], l-l side +1 or -1). Fails, naming the follower, on a
/// preset that does not apply or a follower whose law has the wrong number of leaders or separations.
/// The formation's own consistency (ids known, leaders placed before followers) is control::validate's.
Result<control::Formation> to_formation(const bus::FormationCmd& cmd, std::span<const int> robots, double offset_d_m);

/// The command that sets `formation` (explicit followers; seq 0, the sender assigns it).
bus::FormationCmd to_command(const control::Formation& formation);

/// Where one follower stands when its formation is held exactly.
struct SetPoint {
  int id = 0;
  Vec2 axle_m;                // its axle centre on the floor
  std::vector<int> leaders;   // the robots its law follows
  std::vector<double> set_m;  // the law's distance to each of them (offset point to axle centre)
};
/// The set points of `formation` held around `leader` (every robot with the leader's heading, each
/// follower placed by control's own target_point from its leaders' set points): what an operator's
/// view draws. Followers whose leaders are not placed are left out.
std::vector<SetPoint> set_points(const control::Formation& formation, const Pose2& leader, double offset_d_m);

/// The preset names to_formation knows, for an operator's list.
std::span<const char* const> preset_names();

}  // namespace jetswarm::model

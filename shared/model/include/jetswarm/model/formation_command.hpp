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

}  // namespace jetswarm::model

#include "jetswarm/sim/scenario_commands.hpp"

#include "jetswarm/model/formation_command.hpp"

namespace jetswarm::sim {

bus::FormationCmd formation_command(const Group& group) {
  if (group.formation && !group.formation->followers.empty()) {
    auto cmd = model::to_command(*group.formation);
    cmd.group = group.name;
    return cmd;
  }
  bus::FormationCmd cmd;  // the leader alone (in the default group, as in 1.x: a column of every robot)
  cmd.group = group.name;
  cmd.leader_id = static_cast<std::uint16_t>(group.leader_id);
  cmd.preset = "column";
  cmd.spacing_m = 0.3;
  return cmd;
}

std::optional<bus::GoalCmd> goal_command(const Group& group) {
  const auto* g = std::get_if<control::GoalTask>(&group.task);
  if (g == nullptr) return std::nullopt;
  return bus::GoalCmd{0, g->goal.x(), g->goal.y(), g->speed_mps, group.name};
}

}  // namespace jetswarm::sim

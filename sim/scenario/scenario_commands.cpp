#include "jetswarm/sim/scenario_commands.hpp"

namespace jetswarm::sim {

namespace {

std::uint16_t wire_id(int id) { return static_cast<std::uint16_t>(id); }

bus::FollowerSpec follower_command(const control::FollowerSpec& f) {
  bus::FollowerSpec s;
  s.id = wire_id(f.id);
  if (const auto* lp = std::get_if<control::LPsiSpec>(&f.law)) {
    s.law = bus::FormationLaw::l_psi;
    s.leaders = {wire_id(lp->leader)};
    s.l_m = {lp->l_m};
    s.psi_rad = lp->psi_rad;
    s.frame = lp->frame == control::BearingFrame::World ? bus::BearingFrame::world : bus::BearingFrame::leader;
  } else {
    const auto& ll = std::get<control::LLSpec>(f.law);
    s.law = bus::FormationLaw::l_l;
    s.leaders = {wire_id(ll.leader_i), wire_id(ll.leader_j)};
    s.l_m = {ll.l_ik_m, ll.l_jk_m};
    s.side = static_cast<std::int8_t>(ll.side);
  }
  return s;
}

}  // namespace

bus::FormationCmd formation_command(const Group& group) {
  bus::FormationCmd cmd;
  cmd.leader_id = wire_id(group.leader_id);
  if (!group.formation || group.formation->followers.empty()) {
    cmd.preset = "column";  // the leader alone
    cmd.spacing_m = 0.3;
    return cmd;
  }
  for (const auto& f : group.formation->followers) cmd.followers.push_back(follower_command(f));
  return cmd;
}

std::optional<bus::GoalCmd> goal_command(const Group& group) {
  const auto* g = std::get_if<control::GoalTask>(&group.task);
  if (g == nullptr) return std::nullopt;
  return bus::GoalCmd{0, g->goal.x(), g->goal.y(), g->speed_mps};
}

}  // namespace jetswarm::sim

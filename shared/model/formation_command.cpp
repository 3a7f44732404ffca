#include "jetswarm/model/formation_command.hpp"

#include <map>
#include <string>

namespace jetswarm::model {

namespace {

std::uint16_t wire_id(int id) { return static_cast<std::uint16_t>(id); }

Result<control::FollowerSpec> to_follower(const bus::FollowerSpec& s) {
  control::FollowerSpec spec;
  spec.id = s.id;
  const std::string who = "follower " + std::to_string(s.id);
  if (s.law == bus::FormationLaw::l_psi) {
    if (s.leaders.size() != 1 || s.l_m.size() != 1)
      return Result<control::FollowerSpec>::failure(who + ": l-psi needs one leader and one l");
    spec.law = control::LPsiSpec{
        s.leaders[0], s.l_m[0], wrap_angle(s.psi_rad),
        s.frame == bus::BearingFrame::world ? control::BearingFrame::World : control::BearingFrame::Leader};
  } else {
    if (s.leaders.size() != 2 || s.l_m.size() != 2)
      return Result<control::FollowerSpec>::failure(who + ": l-l needs two leaders and two l");
    spec.law = control::LLSpec{s.leaders[0], s.leaders[1], s.l_m[0], s.l_m[1], s.side >= 0 ? 1 : -1};
  }
  return spec;
}

bus::FollowerSpec to_wire(const control::FollowerSpec& f) {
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

std::vector<int> preset_members(int leader_id, std::span<const int> robots) {
  std::vector<int> ids{leader_id};
  for (int id : robots)
    if (id != leader_id) ids.push_back(id);
  return ids;
}

Result<control::Formation> to_formation(const bus::FormationCmd& cmd, std::span<const int> robots, double offset_d_m) {
  if (!cmd.preset.empty())
    return control::formation_preset(cmd.preset, preset_members(cmd.leader_id, robots), cmd.spacing_m, offset_d_m);
  control::Formation f;
  f.leader_id = cmd.leader_id;
  for (const auto& s : cmd.followers) {
    auto spec = to_follower(s);
    if (!spec) return spec.error();
    f.followers.push_back(std::move(spec).value());
  }
  return f;
}

bus::FormationCmd to_command(const control::Formation& formation) {
  bus::FormationCmd cmd;
  cmd.leader_id = wire_id(formation.leader_id);
  for (const auto& f : formation.followers) cmd.followers.push_back(to_wire(f));
  return cmd;
}

std::vector<SetPoint> set_points(const control::Formation& formation, const Pose2& leader, double offset_d_m) {
  std::map<int, Pose2> placed{{formation.leader_id, leader}};  // set-point poses, headings aligned
  std::vector<SetPoint> out;
  for (const auto& spec : formation.followers) {
    std::vector<Pose2> leaders;
    for (int l : spec.leaders())
      if (placed.count(l) != 0U) leaders.push_back(placed.at(l));
    if (leaders.size() != spec.leaders().size()) continue;
    const Vec2 target = control::target_point(spec, leaders);  // the follower's offset point
    const Vec2 axle = target - offset_d_m * unit(leader.heading_rad);
    placed[spec.id] = {axle.x(), axle.y(), leader.heading_rad};
    SetPoint p{spec.id, axle, spec.leaders(), {}};
    if (const auto* lp = std::get_if<control::LPsiSpec>(&spec.law)) p.set_m = {lp->l_m};
    if (const auto* ll = std::get_if<control::LLSpec>(&spec.law)) p.set_m = {ll->l_ik_m, ll->l_jk_m};
    out.push_back(std::move(p));
  }
  return out;
}

std::span<const char* const> preset_names() { return control::preset_names(); }

}  // namespace jetswarm::model

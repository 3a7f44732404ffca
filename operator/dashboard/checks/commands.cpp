#include "jetswarm/checks/commands.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "jetswarm/model/control_config.hpp"
#include "jetswarm/model/formation_command.hpp"

namespace jetswarm::checks {

namespace {

Refusal bad(std::string message) { return {400, std::move(message)}; }
Refusal unprocessable(std::string message) { return {422, std::move(message)}; }

// Shortest text that reads back as the same double (like JSON's).
std::string fmt_num(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

Refused prefixed(const std::string& where, Refused r) {
  if (r) r->message = where + ": " + r->message;
  return r;
}

Refused known_robot(int id, const std::string& field, std::span<const int> known) {
  if (std::find(known.begin(), known.end(), id) == known.end())
    return unprocessable("unknown robot " + std::to_string(id) + " in '" + field +
                         "' (no state or pose heard from it)");
  return std::nullopt;
}

Refused check_follower(const bus::FollowerSpec& s, std::span<const int> known, const Limits& limits) {
  if (auto r = known_robot(s.id, "id", known)) return r;
  const bool lpsi = s.law == bus::FormationLaw::l_psi;
  const std::size_t n = lpsi ? 1 : 2;
  const std::string law = lpsi ? "lpsi" : "ll";
  if (s.leaders.size() != n) return bad("'leaders' must list exactly " + std::to_string(n) + " robot id(s) for " + law);
  if (s.l_m.size() != n) return bad("'l_m' must give " + std::to_string(n) + " separation(s), one per leader");
  for (std::size_t k = 0; k < n; ++k) {
    if (auto r = known_robot(s.leaders[k], "leaders[" + std::to_string(k) + "]", known)) return r;
    if (auto r = in_range("l_m[" + std::to_string(k) + "]", s.l_m[k], 0.0, limits.max_spacing_m, true)) return r;
  }
  if (lpsi) return in_range("psi_rad", s.psi_rad, -2.0 * kPi, 2.0 * kPi);
  if (s.side != 1 && s.side != -1) return unprocessable("'side' must be 1 or -1");
  return std::nullopt;
}

}  // namespace

Refused in_range(const std::string& field, double v, double lo, double hi, bool lo_open) {
  const bool in = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (in) return std::nullopt;
  return unprocessable("'" + field + "' = " + fmt_num(v) + " not in " + (lo_open ? "(" : "[") + fmt_num(lo) + ", " +
                       fmt_num(hi) + "]");
}

Refused check_goal(const bus::GoalCmd& cmd, const Limits& limits) {
  const double c = limits.max_coordinate_m;
  if (auto r = in_range("x_m", cmd.x_m, -c, c)) return r;
  if (auto r = in_range("y_m", cmd.y_m, -c, c)) return r;
  return in_range("speed_mps", cmd.speed_mps, 0.0, limits.max_speed_mps, true);
}

Refused check_path(const bus::PathCmd& cmd, const Limits& limits) {
  if (cmd.waypoints.empty()) return bad("'waypoints' must be a non-empty array of [x_m, y_m]");
  if (cmd.waypoints.size() > limits.max_waypoints)
    return unprocessable("at most " + std::to_string(limits.max_waypoints) + " waypoints");
  const double c = limits.max_coordinate_m;
  for (std::size_t k = 0; k < cmd.waypoints.size(); ++k) {
    const std::string where = "waypoints[" + std::to_string(k) + "]";
    if (auto r = prefixed(where, in_range("x_m", cmd.waypoints[k].x_m, -c, c))) return r;
    if (auto r = prefixed(where, in_range("y_m", cmd.waypoints[k].y_m, -c, c))) return r;
  }
  return in_range("speed_mps", cmd.speed_mps, 0.0, limits.max_speed_mps, true);
}

Refused check_params(const bus::ParamsCmd& cmd) {
  if (cmd.params.empty()) return bad("'params' must be a non-empty object of gain: value");
  for (const auto& p : cmd.params)
    if (auto why = model::refuse_live_param(p.key, p.value)) return unprocessable(*why);
  return std::nullopt;
}

Refused check_formation(const bus::FormationCmd& cmd, std::span<const int> known_robots, const Limits& limits) {
  if (auto r = known_robot(cmd.leader_id, "leader", known_robots)) return r;
  const bool has_preset = !cmd.preset.empty();
  if (has_preset == !cmd.followers.empty()) return bad("give either 'preset' (with 'spacing_m') or 'followers'");
  if (auto why = bus::refuse_group_name(cmd.group)) return bad("'group': " + *why);
  if (!cmd.members.empty() && !has_preset) return bad("'members' go with a preset (the followers are the members)");
  std::vector<int> over(known_robots.begin(), known_robots.end());  // the robots the preset is laid over
  if (const auto members = bus::group_members(cmd); has_preset && !members.empty()) {
    over.clear();
    for (std::size_t k = 0; k < members.size(); ++k) {
      if (auto r = known_robot(members[k], k == 0 ? "leader" : "members[" + std::to_string(k - 1) + "]", known_robots))
        return r;
      if (std::find(over.begin(), over.end(), members[k]) != over.end())
        return bad("robot " + std::to_string(members[k]) + " is in 'members' twice (or is the leader)");
      over.push_back(members[k]);
    }
  }
  if (has_preset) {
    if (auto r = in_range("spacing_m", cmd.spacing_m, 0.0, limits.max_spacing_m, true)) return r;
    // The firmware's own expansion, with the robots it would use: the leader, then the members (or, in
    // the default group without members, every other robot by id).
    if (const auto f = model::to_formation(cmd, over, limits.offset_d_m); !f)
      return unprocessable("preset '" + cmd.preset + "': " + f.error().message);
    return std::nullopt;
  }
  if (cmd.followers.size() > bus::kMaxRobots) return unprocessable("too many followers");
  for (std::size_t k = 0; k < cmd.followers.size(); ++k)
    if (auto r =
            prefixed("followers[" + std::to_string(k) + "]", check_follower(cmd.followers[k], known_robots, limits)))
      return r;
  const auto f = model::to_formation(cmd, known_robots, limits.offset_d_m);  // the shape is checked above
  if (!f) return unprocessable("formation: " + f.error().message);
  if (const auto valid = control::validate(*f, known_robots); !valid)
    return unprocessable("formation: " + valid.error().message);
  return std::nullopt;
}

}  // namespace jetswarm::checks

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "jetswarm/exit_code.hpp"
#include "jetswarm/sim/scenario_commands.hpp"
#include "jetswarm/swarmctl/commands.hpp"

namespace jetswarm::swarmctl {

namespace {

int refuse(const char* what, const checks::Refusal& r) {
  std::fprintf(stderr, "swarmctl %s: refused: %s\n", what, r.message.c_str());
  return kExitBadInput;
}

int bad_input(const char* what, const std::string& problem) {
  std::fprintf(stderr, "swarmctl %s: %s\n", what, problem.c_str());
  return kExitBadInput;
}

}  // namespace

jetswarm::Result<std::vector<bus::Waypoint>> parse_waypoints(const std::vector<std::string>& points) {
  std::vector<bus::Waypoint> out;
  for (const auto& p : points) {
    double x = 0.0;
    double y = 0.0;
    if (std::sscanf(p.c_str(), "%lf,%lf", &x, &y) != 2 || !std::isfinite(x) || !std::isfinite(y))
      return jetswarm::Result<std::vector<bus::Waypoint>>::failure("'" + p + "' is not x,y");
    out.push_back({x, y});
  }
  return out;
}

jetswarm::Result<std::vector<bus::Param>> parse_params(const std::vector<std::string>& pairs) {
  std::vector<bus::Param> out;
  for (const auto& p : pairs) {
    const auto eq = p.find('=');
    char* end = nullptr;
    const double v =
        eq == std::string::npos ? std::numeric_limits<double>::quiet_NaN() : std::strtod(p.c_str() + eq + 1, &end);
    if (eq == std::string::npos || end == nullptr || *end != '\0' || !std::isfinite(v))
      return jetswarm::Result<std::vector<bus::Param>>::failure("'" + p + "' is not key=number");
    out.push_back({p.substr(0, eq), v});
  }
  return out;
}

int send_formation(const Options& o, const FormationArgs& args) {
  if (auto why = bus::refuse_group_name(args.group)) return bad_input("formation", "--group: " + *why);
  std::vector<bus::FormationCmd> cmds;
  if (!args.scenario.empty()) {
    for (const auto& g : sim::load_scenario(args.scenario).groups) cmds.push_back(sim::formation_command(g));
  } else if (!args.preset.empty()) {
    bus::FormationCmd cmd;
    cmd.leader_id = static_cast<std::uint16_t>(args.leader_id);
    cmd.preset = args.preset;
    cmd.spacing_m = args.spacing_m;
    cmd.group = args.group;
    for (int id : args.members) cmd.members.push_back(static_cast<std::uint16_t>(id));
    cmds.push_back(std::move(cmd));
  } else {
    return bad_input("formation", "give a preset or --scenario FILE");
  }
  int worst = kExitOk;
  for (const auto& cmd : cmds) {
    Options to = o;
    const auto members = bus::group_members(cmd);
    if (to.robots.empty()) to.robots.assign(members.begin(), members.end());  // the group it defines
    const auto check = [&](std::span<const int> heard) { return checks::check_formation(cmd, heard, o.limits); };
    worst = std::max(worst, deliver(to, cmd, check));
  }
  return worst;
}

int send_goal(const Options& o, const GoalArgs& args) {
  if (auto why = bus::refuse_group_name(args.group)) return bad_input("goal", "--group: " + *why);
  std::vector<bus::GoalCmd> cmds;
  if (!args.scenario.empty()) {
    for (const auto& g : sim::load_scenario(args.scenario).groups)
      if (auto from_scenario = sim::goal_command(g)) cmds.push_back(*from_scenario);
    if (cmds.empty()) return bad_input("goal", args.scenario + " has no goal task");
  } else if (args.xy_m.size() == 2) {
    cmds.push_back(bus::GoalCmd{0, args.xy_m[0], args.xy_m[1], args.speed_mps, args.group});
  } else {
    return bad_input("goal", "give x y or --scenario FILE");
  }
  for (const auto& cmd : cmds)
    if (auto r = checks::check_goal(cmd, o.limits)) return refuse("goal", *r);
  int worst = kExitOk;
  for (const auto& cmd : cmds) worst = std::max(worst, deliver(o, cmd));
  return worst;
}

int send_path(const Options& o, const std::vector<std::string>& points, double speed_mps, const std::string& group) {
  if (auto why = bus::refuse_group_name(group)) return bad_input("path", "--group: " + *why);
  auto waypoints = parse_waypoints(points);
  if (!waypoints) return bad_input("path", waypoints.error().message);
  const bus::PathCmd cmd{0, std::move(waypoints).value(), speed_mps, group};
  if (auto r = checks::check_path(cmd, o.limits)) return refuse("path", *r);
  return deliver(o, cmd);
}

int send_params(const Options& o, const std::vector<std::string>& pairs, const std::string& group) {
  if (auto why = bus::refuse_group_name(group)) return bad_input("params", "--group: " + *why);
  auto params = parse_params(pairs);
  if (!params) return bad_input("params", params.error().message);
  const bus::ParamsCmd cmd{0, std::move(params).value(), group};
  if (auto r = checks::check_params(cmd)) return refuse("params", *r);
  return deliver(o, cmd);
}

int send_estop(const Options& o, bool engaged) { return deliver(o, bus::EstopCmd{0, engaged}); }

}  // namespace jetswarm::swarmctl

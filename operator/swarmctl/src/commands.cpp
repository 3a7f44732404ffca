#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>

#include "jetswarm/bus/estop_latch.hpp"
#include "jetswarm/control/formation.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/geometry.hpp"
#include "jetswarm/sim/scenario_commands.hpp"
#include "jetswarm/stop_signal.hpp"
#include "jetswarm/swarmctl/commands.hpp"
#include "jetswarm/time.hpp"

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

// The next camera frame within the timeout (nullopt: none came).
std::optional<bus::Poses> next_poses(const Options& o) {
  zmq::context_t ctx(1);
  bus::Subscriber sub(ctx, o.backend);
  sub.subscribe(bus::kPosesTopic);
  const double until = monotonic_s() + o.timeout_s;
  while (!stop_requested() && monotonic_s() < until) {
    if (auto r = sub.receive(std::chrono::milliseconds(50)))
      if (const auto* p = std::get_if<bus::Poses>(&r->message)) return *p;
  }
  return std::nullopt;
}

// --assign nearest: the members reordered so that each takes the slot nearest where it stands.
jetswarm::Result<std::vector<std::uint16_t>> nearest_members(const Options& o, const bus::FormationCmd& cmd) {
  using R = jetswarm::Result<std::vector<std::uint16_t>>;
  const auto poses = next_poses(o);
  if (!poses)
    return R::failure("--assign nearest: no camera frame (topic poses) within " + std::to_string(o.timeout_s) +
                      " s: it needs to see where the robots stand");
  std::map<int, Vec2> at;
  std::optional<Pose2> leader;
  for (const auto& rp : poses->robots) {
    at[rp.id] = {rp.x_m, rp.y_m};
    if (rp.id == cmd.leader_id) leader = Pose2{rp.x_m, rp.y_m, rp.heading_rad};
  }
  if (!leader)
    return R::failure("--assign nearest: the camera does not see the leader " + std::to_string(cmd.leader_id));
  std::vector<int> ids{cmd.leader_id};
  if (cmd.members.empty()) {  // the default group: every robot the camera sees
    for (const auto& [id, p] : at)
      if (id != cmd.leader_id) ids.push_back(id);
  } else {
    for (auto id : cmd.members) ids.push_back(id);
  }
  auto assigned = control::assign_preset_slots(cmd.preset, ids, cmd.spacing_m, o.limits.offset_d_m, *leader, at);
  if (!assigned) return R::failure(assigned.error().message);
  return std::vector<std::uint16_t>(assigned->begin() + 1, assigned->end());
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
    if (args.assign != "order")
      return bad_input("formation", "--assign gives out a preset's slots: not with --scenario");
    for (const auto& g : sim::load_scenario(args.scenario).groups) cmds.push_back(sim::formation_command(g));
  } else if (!args.preset.empty()) {
    bus::FormationCmd cmd;
    cmd.leader_id = static_cast<std::uint16_t>(args.leader_id);
    cmd.preset = args.preset;
    cmd.spacing_m = args.spacing_m;
    cmd.group = args.group;
    for (int id : args.members) cmd.members.push_back(static_cast<std::uint16_t>(id));
    if (args.assign == "nearest") {
      auto members = nearest_members(o, cmd);
      if (!members) return bad_input("formation", members.error().message);
      cmd.members = std::move(members).value();
      std::string order;
      for (auto id : cmd.members) order += (order.empty() ? "" : ",") + std::to_string(id);
      std::printf("swarmctl formation: slots by where the robots stand: --members %s\n", order.c_str());
    }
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

int send_estop(const Options& o, bool engaged) {
  // An engage is a new id; a resume's ids are filled in by deliver() from what it hears in force.
  if (engaged) return deliver(o, bus::EstopCmd{0, {bus::new_engage_id()}, {}});
  return deliver(o, bus::EstopCmd{0, {}, {}});
}

}  // namespace jetswarm::swarmctl

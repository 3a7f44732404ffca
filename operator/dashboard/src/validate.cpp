#include "jetswarm/dashboard/validate.hpp"

#include <nlohmann/json.hpp>

namespace jetswarm::dashboard {

using nlohmann::json;

namespace {

HttpError bad(std::string message) { return {400, std::move(message)}; }

// The body as a JSON object, or a 400 naming what is wrong with it.
Checked<json> parse_object(std::string_view body) {
  json j = json::parse(body.begin(), body.end(), nullptr, false);
  if (j.is_discarded()) return Checked<json>::failure(bad("malformed JSON body"));
  if (!j.is_object()) return Checked<json>::failure(bad("the body must be a JSON object"));
  return j;
}

// A required number field (its range is for jetswarm::checks).
Checked<double> number(const json& j, const std::string& field) {
  const auto it = j.find(field);
  if (it == j.end()) return Checked<double>::failure(bad("missing field '" + field + "'"));
  if (!it->is_number()) return Checked<double>::failure(bad("'" + field + "' must be a number"));
  return it->get<double>();
}

// The optional "group" field ("" when absent: the default group).
Checked<std::string> group_field(const json& j) {
  using R = Checked<std::string>;
  const auto it = j.find("group");
  if (it == j.end() || it->is_null()) return std::string();
  if (!it->is_string()) return R::failure(bad("'group' must be a group name (a string)"));
  if (auto why = bus::refuse_group_name(it->get<std::string>())) return R::failure({422, "'group': " + *why});
  return it->get<std::string>();
}

// An id that fits the wire's uint16 (whether it is known is for jetswarm::checks).
Checked<std::uint16_t> robot_id(const json& v, const std::string& field) {
  using R = Checked<std::uint16_t>;
  if (!v.is_number_integer()) return R::failure(bad("'" + field + "' must be an integer robot id"));
  const auto id = v.get<long long>();
  if (id < 0 || id > 65535)
    return R::failure({422, "'" + field + "' = " + std::to_string(id) + " is not a robot id (0..65535)"});
  return static_cast<std::uint16_t>(id);
}

Checked<bus::Waypoint> waypoint(const json& w, const std::string& field) {
  using R = Checked<bus::Waypoint>;
  if (w.is_array()) {
    if (w.size() != 2 || !w[0].is_number() || !w[1].is_number())
      return R::failure(bad("'" + field + "' must be [x_m, y_m]"));
    return bus::Waypoint{w[0].get<double>(), w[1].get<double>()};
  }
  if (!w.is_object()) return R::failure(bad("'" + field + "' must be [x, y] or {x_m, y_m}"));
  const auto x = number(w, "x_m");
  if (!x) return R::failure({x.error().status, field + ": " + x.error().message});
  const auto y = number(w, "y_m");
  if (!y) return R::failure({y.error().status, field + ": " + y.error().message});
  return bus::Waypoint{*x, *y};
}

// One explicit follower's shape; `where` names it in messages ("followers[1]").
Checked<bus::FollowerSpec> follower(const json& f, const std::string& where) {
  using R = Checked<bus::FollowerSpec>;
  auto fail = [&](const HttpError& e) { return R::failure({e.status, where + ": " + e.message}); };
  if (!f.is_object()) return fail(bad("must be an object"));
  bus::FollowerSpec s;
  if (!f.contains("id")) return fail(bad("missing field 'id'"));
  const auto id = robot_id(f["id"], "id");
  if (!id) return fail(id.error());
  s.id = *id;
  const std::string law = f.value("law", std::string());
  if (law != "lpsi" && law != "ll") return fail(bad("'law' must be \"lpsi\" or \"ll\""));
  s.law = law == "lpsi" ? bus::FormationLaw::l_psi : bus::FormationLaw::l_l;
  const std::size_t n = law == "lpsi" ? 1 : 2;
  // Leaders: "leaders": [..], or "leader": id for l-psi.
  json leaders = f.contains("leaders") ? f["leaders"] : (f.contains("leader") ? json::array({f["leader"]}) : json());
  if (!leaders.is_array() || leaders.size() != n)
    return fail(bad("'leaders' must list exactly " + std::to_string(n) + " robot id(s) for " + law));
  for (std::size_t k = 0; k < n; ++k) {
    const auto l = robot_id(leaders[k], "leaders[" + std::to_string(k) + "]");
    if (!l) return fail(l.error());
    s.leaders.push_back(*l);
  }
  json l_m = f.contains("l_m") && f["l_m"].is_number() ? json::array({f["l_m"]}) : f.value("l_m", json());
  if (!l_m.is_array() || l_m.size() != n)
    return fail(bad("'l_m' must give " + std::to_string(n) + " separation(s), one per leader"));
  for (std::size_t k = 0; k < n; ++k) {
    if (!l_m[k].is_number()) return fail(bad("'l_m[" + std::to_string(k) + "]' must be a number"));
    s.l_m.push_back(l_m[k].get<double>());
  }
  if (law == "lpsi") {
    const auto psi = number(f, "psi_rad");
    if (!psi) return fail(psi.error());
    s.psi_rad = *psi;
    const std::string frame = f.value("frame", std::string("leader"));
    if (frame != "leader" && frame != "world") return fail(bad("'frame' must be \"leader\" or \"world\""));
    s.frame = frame == "world" ? bus::BearingFrame::world : bus::BearingFrame::leader;
  } else {
    const auto side = f.value("side", json(1));
    if (!side.is_number_integer() || (side.get<int>() != 1 && side.get<int>() != -1))
      return fail({422, "'side' must be 1 or -1"});
    s.side = static_cast<std::int8_t>(side.get<int>());
  }
  return s;
}

template <class T>
Checked<T> checked(T cmd, const checks::Refused& refused) {
  if (refused) return Checked<T>::failure(*refused);
  return cmd;
}

}  // namespace

Checked<bus::FormationCmd> parse_formation(std::string_view body, std::span<const int> known_robots,
                                           const Limits& limits) {
  using R = Checked<bus::FormationCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  bus::FormationCmd cmd;
  if (!j->contains("leader")) return R::failure(bad("missing field 'leader'"));
  const auto leader = robot_id((*j)["leader"], "leader");
  if (!leader) return R::failure(leader.error());
  cmd.leader_id = *leader;
  const auto group = group_field(*j);
  if (!group) return R::failure(group.error());
  cmd.group = *group;
  if (const auto m = j->find("members"); m != j->end()) {
    if (!m->is_array() || m->size() > bus::kMaxRobots)
      return R::failure(bad("'members' must be an array of robot ids"));
    for (std::size_t k = 0; k < m->size(); ++k) {
      const auto id = robot_id((*m)[k], "members[" + std::to_string(k) + "]");
      if (!id) return R::failure(id.error());
      cmd.members.push_back(*id);
    }
  }
  const bool has_preset = j->contains("preset");
  const bool has_followers = j->contains("followers");
  if (has_preset == has_followers) return R::failure(bad("give either 'preset' (with 'spacing_m') or 'followers'"));
  if (has_preset) {
    if (!(*j)["preset"].is_string() || (*j)["preset"].get<std::string>().empty())
      return R::failure(bad("'preset' must be a preset's name"));
    cmd.preset = (*j)["preset"].get<std::string>();
    const auto spacing = number(*j, "spacing_m");
    if (!spacing) return R::failure(spacing.error());
    cmd.spacing_m = *spacing;
  } else {
    const auto& followers = (*j)["followers"];
    if (!followers.is_array() || followers.empty())
      return R::failure(bad("'followers' must be a non-empty array of follower objects"));
    if (followers.size() > bus::kMaxRobots) return R::failure({422, "too many followers"});
    for (std::size_t k = 0; k < followers.size(); ++k) {
      auto s = follower(followers[k], "followers[" + std::to_string(k) + "]");
      if (!s) return R::failure(s.error());
      cmd.followers.push_back(std::move(s).value());
    }
  }
  const auto refused = checks::check_formation(cmd, known_robots, limits);
  return checked(std::move(cmd), refused);
}

Checked<bus::GoalCmd> parse_goal(std::string_view body, const Limits& limits) {
  using R = Checked<bus::GoalCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const auto x = number(*j, "x_m");
  if (!x) return R::failure(x.error());
  const auto y = number(*j, "y_m");
  if (!y) return R::failure(y.error());
  const auto v = number(*j, "speed_mps");
  if (!v) return R::failure(v.error());
  const auto group = group_field(*j);
  if (!group) return R::failure(group.error());
  const bus::GoalCmd cmd{0, *x, *y, *v, *group};
  return checked(cmd, checks::check_goal(cmd, limits));
}

Checked<bus::PathCmd> parse_path(std::string_view body, const Limits& limits) {
  using R = Checked<bus::PathCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const auto it = j->find("waypoints");
  if (it == j->end() || !it->is_array() || it->empty())
    return R::failure(bad("'waypoints' must be a non-empty array of [x_m, y_m]"));
  if (it->size() > limits.max_waypoints)
    return R::failure({422, "at most " + std::to_string(limits.max_waypoints) + " waypoints"});
  bus::PathCmd cmd;
  for (std::size_t k = 0; k < it->size(); ++k) {
    const auto w = waypoint((*it)[k], "waypoints[" + std::to_string(k) + "]");
    if (!w) return R::failure(w.error());
    cmd.waypoints.push_back(*w);
  }
  const auto v = number(*j, "speed_mps");
  if (!v) return R::failure(v.error());
  cmd.speed_mps = *v;
  const auto group = group_field(*j);
  if (!group) return R::failure(group.error());
  cmd.group = *group;
  const auto refused = checks::check_path(cmd, limits);
  return checked(std::move(cmd), refused);
}

Checked<bus::ParamsCmd> parse_params(std::string_view body, const Limits& /*limits*/) {
  using R = Checked<bus::ParamsCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const auto it = j->find("params");
  if (it == j->end() || !it->is_object() || it->empty())
    return R::failure(bad("'params' must be a non-empty object of gain: value"));
  bus::ParamsCmd cmd;
  for (const auto& [key, value] : it->items()) {
    if (!value.is_number()) return R::failure(bad("'" + key + "' must be a number"));
    cmd.params.push_back({key, value.get<double>()});
  }
  const auto group = group_field(*j);
  if (!group) return R::failure(group.error());
  cmd.group = *group;
  const auto refused = checks::check_params(cmd);
  return checked(std::move(cmd), refused);
}

}  // namespace jetswarm::dashboard

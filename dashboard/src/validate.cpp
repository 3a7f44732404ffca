#include "jetswarm/dashboard/validate.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <nlohmann/json.hpp>

#include "jetswarm/control/formation.hpp"

namespace jetswarm::dashboard {

using nlohmann::json;

namespace {

constexpr std::array<GainKey, 4> kGainKeys{
    {{"k_l_per_s", true}, {"k_psi_per_s", true}, {"ki_l_per_s2", false}, {"ki_psi_per_s2", false}}};

HttpError bad(std::string message) { return {400, std::move(message)}; }
HttpError unprocessable(std::string message) { return {422, std::move(message)}; }

std::string fmt_num(double v) {
  json j = v;
  return j.dump();
}

// The body as a JSON object, or a 400 naming what is wrong with it.
Checked<json> parse_object(std::string_view body) {
  json j = json::parse(body.begin(), body.end(), nullptr, false);
  if (j.is_discarded()) return Checked<json>::failure(bad("malformed JSON body"));
  if (!j.is_object()) return Checked<json>::failure(bad("the body must be a JSON object"));
  return j;
}

// A required number field: present, a number, finite, within [lo, hi] (open at lo when lo_open).
Checked<double> number(const json& j, const std::string& field, double lo, double hi, bool lo_open = false) {
  const auto it = j.find(field);
  if (it == j.end()) return Checked<double>::failure(bad("missing field '" + field + "'"));
  if (!it->is_number()) return Checked<double>::failure(bad("'" + field + "' must be a number"));
  const double v = it->get<double>();
  const bool in = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!in)
    return Checked<double>::failure(unprocessable("'" + field + "' = " + fmt_num(v) + " not in " +
                                                  (lo_open ? "(" : "[") + fmt_num(lo) + ", " + fmt_num(hi) + "]"));
  return v;
}

Checked<int> robot_id(const json& v, const std::string& field, std::span<const int> known) {
  if (!v.is_number_integer()) return Checked<int>::failure(bad("'" + field + "' must be an integer robot id"));
  const auto id = v.get<long long>();
  if (id < 0 || id > 65535)
    return Checked<int>::failure(
        unprocessable("'" + field + "' = " + std::to_string(id) + " is not a robot id (0..65535)"));
  if (std::find(known.begin(), known.end(), static_cast<int>(id)) == known.end())
    return Checked<int>::failure(
        unprocessable("unknown robot " + std::to_string(id) + " in '" + field + "' (no state or pose heard from it)"));
  return static_cast<int>(id);
}

Checked<bus::Waypoint> waypoint(const json& w, const std::string& field, const Limits& limits) {
  const double c = limits.max_coordinate_m;
  if (w.is_array()) {
    if (w.size() != 2 || !w[0].is_number() || !w[1].is_number())
      return Checked<bus::Waypoint>::failure(bad("'" + field + "' must be [x_m, y_m]"));
    json o = {{"x_m", w[0]}, {"y_m", w[1]}};
    return waypoint(o, field, limits);
  }
  if (!w.is_object()) return Checked<bus::Waypoint>::failure(bad("'" + field + "' must be [x, y] or {x_m, y_m}"));
  const auto x = number(w, "x_m", -c, c);
  if (!x) return Checked<bus::Waypoint>::failure({x.error().status, field + ": " + x.error().message});
  const auto y = number(w, "y_m", -c, c);
  if (!y) return Checked<bus::Waypoint>::failure({y.error().status, field + ": " + y.error().message});
  return bus::Waypoint{*x, *y};
}

// One explicit follower; `where` names it in messages ("followers[1]").
Checked<bus::FollowerSpec> follower(const json& f, const std::string& where, std::span<const int> known,
                                    const Limits& limits) {
  using R = Checked<bus::FollowerSpec>;
  auto fail = [&](const HttpError& e) { return R::failure({e.status, where + ": " + e.message}); };
  if (!f.is_object()) return fail(bad("must be an object"));
  bus::FollowerSpec s;
  if (!f.contains("id")) return fail(bad("missing field 'id'"));
  const auto id = robot_id(f["id"], "id", known);
  if (!id) return fail(id.error());
  s.id = static_cast<std::uint16_t>(*id);
  const std::string law = f.value("law", std::string());
  if (law != "lpsi" && law != "ll") return fail(bad("'law' must be \"lpsi\" or \"ll\""));
  s.law = law == "lpsi" ? bus::FormationLaw::l_psi : bus::FormationLaw::l_l;
  const std::size_t n = law == "lpsi" ? 1 : 2;
  // Leaders: "leaders": [..], or "leader": id for l-psi.
  json leaders = f.contains("leaders") ? f["leaders"] : (f.contains("leader") ? json::array({f["leader"]}) : json());
  if (!leaders.is_array() || leaders.size() != n)
    return fail(bad("'leaders' must list exactly " + std::to_string(n) + " robot id(s) for " + law));
  for (std::size_t k = 0; k < n; ++k) {
    const auto l = robot_id(leaders[k], "leaders[" + std::to_string(k) + "]", known);
    if (!l) return fail(l.error());
    s.leaders.push_back(static_cast<std::uint16_t>(*l));
  }
  json l_m = f.contains("l_m") && f["l_m"].is_number() ? json::array({f["l_m"]}) : f.value("l_m", json());
  if (!l_m.is_array() || l_m.size() != n)
    return fail(bad("'l_m' must give " + std::to_string(n) + " separation(s), one per leader"));
  for (std::size_t k = 0; k < n; ++k) {
    const auto l = number(json{{"l_m[" + std::to_string(k) + "]", l_m[k]}}, "l_m[" + std::to_string(k) + "]", 0.0,
                          limits.max_spacing_m, true);
    if (!l) return fail(l.error());
    s.l_m.push_back(*l);
  }
  if (law == "lpsi") {
    const auto psi = number(f, "psi_rad", -2.0 * kPi, 2.0 * kPi);
    if (!psi) return fail(psi.error());
    s.psi_rad = *psi;
    const std::string frame = f.value("frame", std::string("leader"));
    if (frame != "leader" && frame != "world") return fail(bad("'frame' must be \"leader\" or \"world\""));
    s.frame = frame == "world" ? bus::BearingFrame::world : bus::BearingFrame::leader;
  } else {
    const auto side = f.value("side", json(1));
    if (!side.is_number_integer() || (side.get<int>() != 1 && side.get<int>() != -1))
      return fail(unprocessable("'side' must be 1 or -1"));
    s.side = static_cast<std::int8_t>(side.get<int>());
  }
  return s;
}

control::Formation to_control(const bus::FormationCmd& cmd) {
  control::Formation f;
  f.leader_id = cmd.leader_id;
  for (const auto& s : cmd.followers) {
    control::FollowerSpec c;
    c.id = s.id;
    if (s.law == bus::FormationLaw::l_psi)
      c.law = control::LPsiSpec{
          s.leaders[0], s.l_m[0], s.psi_rad,
          s.frame == bus::BearingFrame::world ? control::BearingFrame::World : control::BearingFrame::Leader};
    else
      c.law = control::LLSpec{s.leaders[0], s.leaders[1], s.l_m[0], s.l_m[1], s.side};
    f.followers.push_back(c);
  }
  return f;
}

}  // namespace

std::span<const GainKey> gain_keys() { return kGainKeys; }

Checked<bus::FormationCmd> parse_formation(std::string_view body, std::span<const int> known_robots,
                                           const Limits& limits) {
  using R = Checked<bus::FormationCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  bus::FormationCmd cmd;
  if (!j->contains("leader")) return R::failure(bad("missing field 'leader'"));
  const auto leader = robot_id((*j)["leader"], "leader", known_robots);
  if (!leader) return R::failure(leader.error());
  cmd.leader_id = static_cast<std::uint16_t>(*leader);
  const bool has_preset = j->contains("preset");
  const bool has_followers = j->contains("followers");
  if (has_preset == has_followers) return R::failure(bad("give either 'preset' (with 'spacing_m') or 'followers'"));
  if (has_preset) {
    if (!(*j)["preset"].is_string()) return R::failure(bad("'preset' must be a string"));
    cmd.preset = (*j)["preset"].get<std::string>();
    const auto spacing = number(*j, "spacing_m", 0.0, limits.max_spacing_m, true);
    if (!spacing) return R::failure(spacing.error());
    cmd.spacing_m = *spacing;
    // The firmware's own expansion, with the robots it would use: the leader, then the others by id.
    std::vector<int> ids{*leader};
    for (int id : known_robots)
      if (id != *leader) ids.push_back(id);
    std::string error;
    if (!control::formation_preset(cmd.preset, ids, cmd.spacing_m, limits.offset_d_m, &error))
      return R::failure(unprocessable("preset '" + cmd.preset + "': " + error));
    return cmd;
  }
  const auto& followers = (*j)["followers"];
  if (!followers.is_array() || followers.empty())
    return R::failure(bad("'followers' must be a non-empty array of follower objects"));
  if (followers.size() > bus::kMaxRobots) return R::failure(unprocessable("too many followers"));
  for (std::size_t k = 0; k < followers.size(); ++k) {
    auto s = follower(followers[k], "followers[" + std::to_string(k) + "]", known_robots, limits);
    if (!s) return R::failure(s.error());
    cmd.followers.push_back(std::move(s).value());
  }
  const std::vector<int> known(known_robots.begin(), known_robots.end());
  if (const std::string error = control::validate(to_control(cmd), known); !error.empty())
    return R::failure(unprocessable("formation: " + error));
  return cmd;
}

Checked<bus::GoalCmd> parse_goal(std::string_view body, const Limits& limits) {
  using R = Checked<bus::GoalCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const double c = limits.max_coordinate_m;
  const auto x = number(*j, "x_m", -c, c);
  if (!x) return R::failure(x.error());
  const auto y = number(*j, "y_m", -c, c);
  if (!y) return R::failure(y.error());
  const auto v = number(*j, "speed_mps", 0.0, limits.max_speed_mps, true);
  if (!v) return R::failure(v.error());
  return bus::GoalCmd{0, *x, *y, *v};
}

Checked<bus::PathCmd> parse_path(std::string_view body, const Limits& limits) {
  using R = Checked<bus::PathCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const auto it = j->find("waypoints");
  if (it == j->end() || !it->is_array() || it->empty())
    return R::failure(bad("'waypoints' must be a non-empty array of [x_m, y_m]"));
  if (it->size() > limits.max_waypoints)
    return R::failure(unprocessable("at most " + std::to_string(limits.max_waypoints) + " waypoints"));
  bus::PathCmd cmd;
  for (std::size_t k = 0; k < it->size(); ++k) {
    const auto w = waypoint((*it)[k], "waypoints[" + std::to_string(k) + "]", limits);
    if (!w) return R::failure(w.error());
    cmd.waypoints.push_back(*w);
  }
  const auto v = number(*j, "speed_mps", 0.0, limits.max_speed_mps, true);
  if (!v) return R::failure(v.error());
  cmd.speed_mps = *v;
  return cmd;
}

Checked<bus::ParamsCmd> parse_params(std::string_view body, const Limits& limits) {
  using R = Checked<bus::ParamsCmd>;
  const auto j = parse_object(body);
  if (!j) return R::failure(j.error());
  const auto it = j->find("params");
  if (it == j->end() || !it->is_object() || it->empty())
    return R::failure(bad("'params' must be a non-empty object of gain: value"));
  bus::ParamsCmd cmd;
  for (const auto& [key, value] : it->items()) {
    const auto known = std::find_if(kGainKeys.begin(), kGainKeys.end(), [&](const GainKey& g) { return g.key == key; });
    if (known == kGainKeys.end()) {
      std::string list;
      for (const auto& g : kGainKeys) list += (list.empty() ? "" : ", ") + std::string(g.key);
      return R::failure(unprocessable("unknown parameter '" + key + "' (known: " + list + ")"));
    }
    const auto v = number(*it, key, 0.0, limits.max_gain, known->strictly_positive);
    if (!v) return R::failure(v.error());
    cmd.params.push_back({key, *v});
  }
  return cmd;
}

}  // namespace jetswarm::dashboard

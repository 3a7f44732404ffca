#include "jetswarm/sim/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "jetswarm/config.hpp"

namespace jetswarm::sim {

namespace {

using control::BearingFrame;
using control::FollowerSpec;
using control::Formation;
using control::LLSpec;
using control::LPsiSpec;

constexpr double kDeg = kPi / 180.0;

double angle_rad(const ConfigNode& n, const char* deg_key, const char* rad_key, double fallback) {
  if (n.has(deg_key) && n.has(rad_key)) n.fail(deg_key, std::string("give either ") + deg_key + " or " + rad_key);
  if (n.has(deg_key)) return n.number(deg_key) * kDeg;
  return n.number(rad_key, fallback);
}

int robot_id(const ConfigNode& n, const char* key, std::int64_t value) {
  if (value < 0 || value > 65535) n.fail(key, "robot ids are 0..65535, got " + std::to_string(value));
  return static_cast<int>(value);
}

Vec2 point(const ConfigNode& n, const char* key) {
  const auto v = n.numbers(key, 2);
  return {v[0], v[1]};
}

void load_timing(const ConfigNode& root, Scenario& s) {
  const auto t = root.find_table("timing");
  if (!t) return;
  t->allow_only({"physics_rate_hz", "control_rate_hz", "state_rate_hz", "bus_delay_s"});
  s.timing.physics_rate_hz = t->positive("physics_rate_hz", s.timing.physics_rate_hz);
  s.timing.control_rate_hz = t->positive("control_rate_hz", s.timing.control_rate_hz);
  s.timing.state_rate_hz = t->positive("state_rate_hz", s.timing.state_rate_hz);
  s.timing.bus_delay_s = t->non_negative("bus_delay_s", s.timing.bus_delay_s);
  if (s.timing.physics_rate_hz < s.timing.control_rate_hz)
    t->fail("physics_rate_hz", "must be at least control_rate_hz");
}

void load_camera(const ConfigNode& root, Scenario& s) {
  const auto c = root.find_table("camera");
  if (!c) return;
  c->allow_only({"rate_hz", "latency_s", "noise_xy_m", "noise_heading_deg", "drop_probability", "jitter_s"});
  s.camera.jitter_s = c->non_negative("jitter_s", 0.0);
  s.camera.rate_hz = c->positive("rate_hz", s.camera.rate_hz);
  s.camera.latency_s = c->non_negative("latency_s", s.camera.latency_s);
  s.camera.noise_xy_m = c->non_negative("noise_xy_m", s.camera.noise_xy_m);
  s.camera.noise_heading_rad = c->non_negative("noise_heading_deg", 0.0) * kDeg;
  s.camera.drop_probability = c->non_negative("drop_probability", 0.0);
  if (s.camera.drop_probability >= 1.0) c->fail("drop_probability", "must be below 1");
}

void load_robot_params(const ConfigNode& root, Scenario& s) {
  const auto r = root.find_table("robot");
  if (!r) return;
  r->allow_only({"half_separation_m", "max_wheel_speed_mps", "offset_d_m", "pose_timeout_s", "leader_timeout_s",
                 "max_prediction_s"});
  auto& p = s.robot;
  p.half_separation_m = r->positive("half_separation_m", p.half_separation_m);
  p.max_wheel_speed_mps = r->positive("max_wheel_speed_mps", p.max_wheel_speed_mps);
  p.offset_d_m = r->positive("offset_d_m", p.offset_d_m);
  p.pose_timeout_s = r->positive("pose_timeout_s", p.pose_timeout_s);
  p.leader_timeout_s = r->positive("leader_timeout_s", p.leader_timeout_s);
  p.max_prediction_s = r->non_negative("max_prediction_s", p.max_prediction_s);
}

void load_robots(const ConfigNode& root, Scenario& s) {
  std::set<int> ids;
  for (const auto& r : root.tables("robots")) {
    r.allow_only({"id", "start", "wheel_gain", "wheel_dead_band", "wheel_max_mps", "half_separation_m"});
    RobotSetup rs;
    rs.id = robot_id(r, "id", r.integer("id"));
    if (!ids.insert(rs.id).second) r.fail("id", "robot id " + std::to_string(rs.id) + " is used twice");
    const auto st = r.numbers("start", 3);
    rs.start = {st[0], st[1], wrap_angle(st[2] * kDeg)};
    if (const auto g = r.optional_numbers("wheel_gain", 2)) {
      if (!((*g)[0] > 0.0) || !((*g)[1] > 0.0)) r.fail("wheel_gain", "gains must be > 0");
      rs.left_gain = (*g)[0];
      rs.right_gain = (*g)[1];
    }
    if (const auto d = r.optional_numbers("wheel_dead_band", 2)) {
      for (const double v : *d)
        if (!(v >= 0.0 && v < 1.0)) r.fail("wheel_dead_band", "dead bands are duties in [0, 1)");
      rs.left_dead_band_duty = (*d)[0];
      rs.right_dead_band_duty = (*d)[1];
    }
    if (const auto m = r.optional_numbers("wheel_max_mps", 2)) {
      if (!((*m)[0] > 0.0) || !((*m)[1] > 0.0)) r.fail("wheel_max_mps", "top speeds must be > 0");
      rs.left_max_mps = (*m)[0];
      rs.right_max_mps = (*m)[1];
    }
    if (r.has("half_separation_m")) rs.half_separation_m = r.positive("half_separation_m");
    s.robots.push_back(rs);
  }
  if (s.robots.empty()) root.fail("robots", "at least one robot is needed");
}

control::LeaderTask load_task(const ConfigNode& l) {
  const std::string task = l.string("task");
  if (task == "goal") return control::GoalTask{point(l, "goal_m"), l.positive("speed_mps")};
  if (task == "line")
    return control::LineReference{point(l, "start_m"), angle_rad(l, "heading_deg", "heading_rad", 0.0),
                                  l.positive("speed_mps")};
  if (task == "path") {
    std::vector<Vec2> wps;
    for (const auto& row : l.number_rows("waypoints_m", 2)) wps.emplace_back(row[0], row[1]);
    if (wps.size() < 2) l.fail("waypoints_m", "a path needs at least 2 waypoints");
    return control::PolylineReference(std::move(wps), l.positive("speed_mps"));
  }
  if (task == "idle") return std::monostate{};
  l.fail("task", "must be one of: goal, line, path, idle; got '" + task + "'");
}

void load_leader(const ConfigNode& l, Scenario& s, Group& g) {
  l.allow_only({"id", "task", "goal_m", "speed_mps", "start_m", "heading_deg", "heading_rad", "waypoints_m", "tracking",
                "goal"});
  g.leader_id = robot_id(l, "id", l.integer("id"));
  if (s.robot_by_id(g.leader_id) == nullptr)
    l.fail("id", "leader " + std::to_string(g.leader_id) + " is not one of the [[robots]]");
  g.task = load_task(l);
  if (const auto t = l.find_table("tracking")) {
    t->allow_only({"k1_per_s", "k2_per_m2", "k3_per_m"});
    auto& k = s.leader_params.tracking;
    k.k1_per_s = t->positive("k1_per_s", k.k1_per_s);
    k.k2_per_m2 = t->positive("k2_per_m2", k.k2_per_m2);
    k.k3_per_m = t->positive("k3_per_m", k.k3_per_m);
  }
  if (const auto t = l.find_table("goal")) {
    t->allow_only({"k_rho_per_s", "k_alpha_per_s", "tolerance_m"});
    auto& k = s.leader_params.goal;
    k.k_rho_per_s = t->positive("k_rho_per_s", k.k_rho_per_s);
    k.k_alpha_per_s = t->positive("k_alpha_per_s", k.k_alpha_per_s);
    k.tolerance_m = t->positive("tolerance_m", k.tolerance_m);
  }
}

void load_avoidance(const ConfigNode& root, Scenario& s) {
  auto& a = s.leader_params.avoidance;
  if (const auto t = root.find_table("avoidance")) {
    t->allow_only({"robot_radius_m", "delta_m", "k_mu", "entry_margin_m", "lookahead_m", "formation_footprint",
                   "reentry_margin_m"});
    a.use_formation_footprint = t->boolean("formation_footprint", a.use_formation_footprint);
    a.robot_radius_m = t->positive("robot_radius_m", a.robot_radius_m);
    a.delta_m = t->non_negative("delta_m", a.delta_m);
    a.k_mu = t->positive("k_mu", a.k_mu);
    a.entry_margin_m = t->non_negative("entry_margin_m", a.entry_margin_m);
    a.lookahead_m = t->positive("lookahead_m", a.lookahead_m);
    a.reentry_margin_m = t->non_negative("reentry_margin_m", a.reentry_margin_m);
  }
  for (const auto& o : root.optional_tables("obstacles")) {
    o.allow_only({"center_m", "radius_m"});
    s.obstacles.push_back({point(o, "center_m"), o.positive("radius_m")});
  }
}

int side_of(const ConfigNode& f) {
  const std::string side = f.string("side");
  if (side == "left") return 1;
  if (side == "right") return -1;
  f.fail("side", "must be \"left\" or \"right\" (of the line from leaders[0] to leaders[1]), got '" + side + "'");
}

std::vector<int> leader_list(const ConfigNode& f) {
  std::vector<int> out;
  for (auto v : f.integers("leaders")) out.push_back(robot_id(f, "leaders", v));
  return out;
}

void load_formation_gains(const ConfigNode& g, Scenario& s) {
  g.allow_only({"k_l_per_s", "k_psi_per_s", "ki_l_per_s2", "ki_psi_per_s2", "integral_limit_l_mps",
                "integral_limit_psi_radps", "ll_switch_below", "ll_resume_above"});
  auto& k = s.formation_gains;
  k.k_l_per_s = g.positive("k_l_per_s", k.k_l_per_s);
  k.k_psi_per_s = g.positive("k_psi_per_s", k.k_psi_per_s);
  k.ki_l_per_s2 = g.non_negative("ki_l_per_s2", k.ki_l_per_s2);
  k.ki_psi_per_s2 = g.non_negative("ki_psi_per_s2", k.ki_psi_per_s2);
  k.integral_limit_l_mps = g.non_negative("integral_limit_l_mps", k.integral_limit_l_mps);
  k.integral_limit_psi_radps = g.non_negative("integral_limit_psi_radps", k.integral_limit_psi_radps);
  k.ll_switch_below = g.positive("ll_switch_below", k.ll_switch_below);
  k.ll_resume_above = g.positive("ll_resume_above", k.ll_resume_above);
  if (k.ll_resume_above < k.ll_switch_below) g.fail("ll_resume_above", "must be >= ll_switch_below (hysteresis)");
}

// A [formation] table (preset, followers or shape) for the group led by leader_id.
// default_ids: the robots a preset places when the table gives no `order`.
std::pair<Formation, std::string> load_formation(const ConfigNode& ft, Scenario& s, int leader_id,
                                                 const std::vector<int>& default_ids) {
  ft.allow_only({"preset", "spacing_m", "followers", "order", "gains"});
  if (const auto g = ft.find_table("gains")) load_formation_gains(*g, s);
  const double d = s.robot.offset_d_m;
  Formation form;
  form.leader_id = leader_id;
  std::string name;
  if (ft.has("preset")) {
    if (ft.has("followers")) ft.fail("followers", "give either preset or [[formation.followers]], not both");
    name = ft.string("preset");
    std::vector<int> ids;
    if (ft.has("order")) {
      for (auto v : ft.integers("order")) ids.push_back(robot_id(ft, "order", v));
      if (ids.empty() || ids.front() != leader_id) ft.fail("order", "must begin with the leader's id");
    } else {
      ids = default_ids;
    }
    auto f = control::formation_preset(name, ids, ft.positive("spacing_m"), d);
    if (!f) ft.fail("preset", f.error().message);
    form = std::move(f).value();
  } else {
    name = "custom";
    const auto list = ft.tables("followers");
    bool any_offset = false;
    bool all_offset = true;
    for (const auto& f : list) {
      any_offset = any_offset || f.has("offset_m");
      all_offset = all_offset && f.has("offset_m");
    }
    if (any_offset && !all_offset)
      ft.fail("followers", "either every follower gives offset_m (a shape in the leader frame) or none does");
    if (all_offset && !list.empty()) {
      std::vector<control::ShapeSlot> slots;
      for (const auto& f : list) {
        f.allow_only({"id", "offset_m", "leaders"});
        control::ShapeSlot slot;
        slot.id = robot_id(f, "id", f.integer("id"));
        slot.offset_m = point(f, "offset_m");
        if (f.has("leaders")) slot.leaders = leader_list(f);
        if (slot.leaders.size() > 2) f.fail("leaders", "one leader (l-psi) or two (l-l)");
        slots.push_back(slot);
      }
      form = control::formation_from_shape(leader_id, slots, d);
    } else {
      for (const auto& f : list) {
        f.allow_only({"id", "law", "leader", "leaders", "l_m", "psi_deg", "psi_rad", "frame", "side"});
        FollowerSpec spec;
        spec.id = robot_id(f, "id", f.integer("id"));
        const std::string law = f.string("law");
        if (law == "lpsi") {
          LPsiSpec lp;
          lp.leader = robot_id(f, "leader", f.integer("leader"));
          lp.l_m = f.positive("l_m");
          if (!f.has("psi_deg") && !f.has("psi_rad")) f.fail("psi_deg", "missing (required: psi_deg or psi_rad)");
          lp.psi_rad = wrap_angle(angle_rad(f, "psi_deg", "psi_rad", 0.0));
          const std::string frame = f.string("frame", "leader");
          if (frame != "leader" && frame != "world") f.fail("frame", "must be \"leader\" or \"world\"");
          lp.frame = frame == "world" ? BearingFrame::World : BearingFrame::Leader;
          spec.law = lp;
        } else if (law == "ll") {
          const auto leaders = leader_list(f);
          if (leaders.size() != 2) f.fail("leaders", "l-l needs exactly two leaders");
          const auto l = f.numbers("l_m", 2);
          if (!(l[0] > 0.0) || !(l[1] > 0.0)) f.fail("l_m", "distances must be > 0");
          spec.law = LLSpec{leaders[0], leaders[1], l[0], l[1], side_of(f)};
        } else {
          f.fail("law", "must be \"lpsi\" or \"ll\", got '" + law + "'");
        }
        form.followers.push_back(spec);
      }
    }
  }
  std::vector<int> ids;
  for (const auto& r : s.robots) ids.push_back(r.id);
  if (const auto valid = control::validate(form, ids); !valid) ft.fail("", valid.error().message);
  return {form, name};
}

void load_groups(const ConfigNode& root, Scenario& s) {
  if (root.has("groups")) {
    if (root.has("leader") || root.has("formation"))
      root.fail("groups", "give either [[groups]] or a top-level [leader] / [formation], not both");
    const auto list = root.tables("groups");
    if (list.empty()) root.fail("groups", "at least one group is needed");
    for (const auto& gt : list) {
      gt.allow_only({"leader", "formation"});
      Group g;
      load_leader(gt.table("leader"), s, g);
      if (const auto ft = gt.find_table("formation")) {
        if (ft->has("preset") && !ft->has("order"))
          ft->fail("order", "a preset in a [[groups]] entry needs `order` (the group's robot ids, leader first)");
        auto [f, name] = load_formation(*ft, s, g.leader_id, {});
        g.formation = f;
        g.formation_name = name;
      }
      s.groups.push_back(std::move(g));
    }
  } else {
    Group g;
    load_leader(root.table("leader"), s, g);
    if (const auto ft = root.find_table("formation")) {
      std::vector<int> ids{g.leader_id};
      for (const auto& r : s.robots)
        if (r.id != g.leader_id) ids.push_back(r.id);
      auto [f, name] = load_formation(*ft, s, g.leader_id, ids);
      g.formation = f;
      g.formation_name = name;
    }
    s.groups.push_back(std::move(g));
  }
  // Every robot belongs to at most one group.
  std::set<int> seen;
  for (const auto& g : s.groups) {
    for (int id : g.members()) {
      if (!seen.insert(id).second) {
        const std::string key = root.has("groups") ? "groups" : "formation";
        root.fail(key, "robot " + std::to_string(id) + " is in two groups");
      }
    }
  }
}

void load_events(const ConfigNode& root, Scenario& s) {
  for (const auto& e : root.optional_tables("events")) {
    e.allow_only({"at_s", "group", "formation", "task", "goal_m", "speed_mps", "start_m", "heading_deg", "heading_rad",
                  "waypoints_m"});
    Event ev;
    ev.at_s = e.non_negative("at_s", 0.0);
    if (!e.has("at_s")) e.fail("at_s", "missing (required)");
    const auto gi = e.integer("group", 0);
    if (gi < 0 || static_cast<std::size_t>(gi) >= s.groups.size())
      e.fail("group", "no group " + std::to_string(gi) + " (groups are numbered from 0)");
    ev.group = static_cast<std::size_t>(gi);
    const Group& g = s.groups[ev.group];
    if (const auto ft = e.find_table("formation")) {
      auto [f, name] = load_formation(*ft, s, g.leader_id, g.members());
      ev.formation = f;
      ev.formation_name = name;
    }
    if (e.has("task")) ev.task = load_task(e);
    if (!ev.formation && !ev.task)
      e.fail("", "an event changes a formation or a task: give [events.formation] or task");
    s.events.push_back(std::move(ev));
  }
  std::stable_sort(s.events.begin(), s.events.end(), [](const Event& a, const Event& b) { return a.at_s < b.at_s; });
}

void load_safety(const ConfigNode& root, Scenario& s) {
  auto& p = s.robot.safety;
  p.body_radius_m = s.body_radius_m;
  p.safety_distance_m = control::default_safety_distance_m(s.body_radius_m);  // derived unless given
  const auto t = root.find_table("safety");
  if (!t) return;
  t->allow_only({"enabled", "safety_distance_m", "obstacle_margin_m", "barrier_gain", "range_m", "projection_d_m",
                 "arena_m", "stall_time_s", "recover_time_s"});
  p.enabled = t->boolean("enabled", p.enabled);
  p.safety_distance_m = t->positive("safety_distance_m", p.safety_distance_m);
  p.obstacle_margin_m = t->non_negative("obstacle_margin_m", p.obstacle_margin_m);
  p.barrier_gain = t->positive("barrier_gain", p.barrier_gain);
  p.range_m = t->positive("range_m", p.range_m);
  p.projection_d_m = t->positive("projection_d_m", p.projection_d_m);
  p.stall_time_s = t->positive("stall_time_s", p.stall_time_s);
  p.recover_time_s = t->positive("recover_time_s", p.recover_time_s);
  if (const auto a = t->optional_numbers("arena_m", 4)) {
    if (!((*a)[2] > (*a)[0]) || !((*a)[3] > (*a)[1])) t->fail("arena_m", "must be [x_min, y_min, x_max, y_max]");
    p.arena = control::Arena{{(*a)[0], (*a)[1]}, {(*a)[2], (*a)[3]}};
  }
  if (const auto ok = control::check_safety_params(p); !ok) t->fail("safety_distance_m", ok.error().message);
}

void load_scoring(const ConfigNode& root, Scenario& s) {
  const auto t = root.find_table("scoring");
  if (!t) return;
  t->allow_only({"start_s", "settle_threshold_m", "moving_above_mps", "linger_after_goal_s"});
  s.scoring.start_s = t->non_negative("start_s", s.scoring.start_s);
  s.scoring.settle_threshold_m = t->positive("settle_threshold_m", s.scoring.settle_threshold_m);
  s.scoring.moving_above_mps = t->non_negative("moving_above_mps", s.scoring.moving_above_mps);
  s.scoring.linger_after_goal_s = t->non_negative("linger_after_goal_s", s.scoring.linger_after_goal_s);
}

Scenario from_root(const ConfigNode& root, const std::string& file) {
  root.allow_only({"name", "seed", "duration_s", "body_radius_m", "timing", "camera", "robot", "robots", "leader",
                   "avoidance", "obstacles", "formation", "groups", "events", "safety", "scoring"});
  Scenario s;
  s.file = file;
  s.name = root.string("name", file);
  const auto seed = root.integer("seed", 1);
  if (seed < 0) root.fail("seed", "must be >= 0");
  s.seed = static_cast<std::uint64_t>(seed);
  s.duration_s = root.positive("duration_s");
  s.body_radius_m = root.positive("body_radius_m", s.body_radius_m);
  load_timing(root, s);
  load_camera(root, s);
  load_robot_params(root, s);
  load_robots(root, s);
  load_safety(root, s);
  load_groups(root, s);
  load_avoidance(root, s);
  load_events(root, s);
  load_scoring(root, s);
  return s;
}

}  // namespace

std::vector<int> Group::members() const {
  std::vector<int> ids{leader_id};
  if (formation)
    for (const auto& f : formation->followers) ids.push_back(f.id);
  return ids;
}

const RobotSetup* Scenario::robot_by_id(int id) const {
  for (const auto& r : robots)
    if (r.id == id) return &r;
  return nullptr;
}

Scenario load_scenario(const std::string& path) { return from_root(ConfigNode::parse_file(path), path); }

Scenario parse_scenario(const std::string& text, const std::string& source_name) {
  return from_root(ConfigNode::parse_text(text, source_name), source_name);
}

}  // namespace jetswarm::sim

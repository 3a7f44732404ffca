#include "jetswarm/sim/report.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string_view>

namespace jetswarm::sim {

namespace {

using nlohmann::json;

json opt(const std::optional<double>& v) { return v && std::isfinite(*v) ? json(*v) : json(nullptr); }
json num(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

std::string write_atomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return "cannot write " + tmp.string();
    out << content;
    out.flush();
    if (!out) return "failed writing " + tmp.string();
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return "cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message();
  return {};
}

// The CSV text, numbers as an ostream with precision 9 writes them (printf's %.9g, which
// std::to_chars with a precision is specified to match) but several times faster: the trajectories
// of 100 robots took a third of `swarm-sim run` through the stream (docs/PERFORMANCE.md).
class CsvText {
 public:
  CsvText& operator<<(double v) {
    char buf[32];
    const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9);
    text_.append(buf, static_cast<std::size_t>(res.ptr - buf));  // (pointer, size): not replace()'s path
    return *this;
  }
  CsvText& operator<<(int v) {
    char buf[16];
    const auto res = std::to_chars(buf, buf + sizeof buf, v);
    text_.append(buf, static_cast<std::size_t>(res.ptr - buf));  // (pointer, size): not replace()'s path
    return *this;
  }
  CsvText& operator<<(char c) {
    text_.push_back(c);
    return *this;
  }
  CsvText& operator<<(std::string_view s) {
    text_.append(s);
    return *this;
  }
  std::string str() && { return std::move(text_); }
  std::size_t size() const { return text_.size(); }
  std::string_view view() const { return text_; }
  void reserve(std::size_t bytes) { text_.reserve(bytes); }

 private:
  std::string text_;
};

// Columns per follower: the union over the run (events can change a follower's law and leaders).
struct FollowerColumns {
  int id;
  std::vector<int> leaders;
  bool psi = false;
};

std::vector<FollowerColumns> follower_columns(const Result& r) {
  std::vector<FollowerColumns> cols;
  for (const auto& s : r.samples) {
    for (const auto& f : s.followers) {
      auto it = std::find_if(cols.begin(), cols.end(), [&](const FollowerColumns& c) { return c.id == f.id; });
      if (it == cols.end()) {
        cols.push_back({f.id, {}, false});
        it = cols.end() - 1;
      }
      for (int l : f.leaders)
        if (std::find(it->leaders.begin(), it->leaders.end(), l) == it->leaders.end()) it->leaders.push_back(l);
      it->psi = it->psi || f.l_set_m.size() == 1;
    }
  }
  return cols;
}

// The samples trajectories.csv keeps at rate_hz (0: all): the first, then each one at least a period after the
// last kept, and the last.
std::vector<const Sample*> csv_rows(const std::vector<Sample>& samples, double rate_hz) {
  std::vector<const Sample*> rows;
  std::optional<double> next_s;
  for (const auto& s : samples) {
    if (rate_hz > 0.0 && next_s && s.t_s < *next_s - 1e-9 && &s != &samples.back()) continue;
    rows.push_back(&s);
    next_s = s.t_s + (rate_hz > 0.0 ? 1.0 / rate_hz : 0.0);
  }
  return rows;
}

std::string trajectories_csv(const Scenario& sc, const Result& r, double rate_hz) {
  const std::vector<FollowerColumns> cols = follower_columns(r);
  CsvText os;
  os << "t_s";
  for (const auto& rb : sc.robots) {
    const std::string p = "r" + std::to_string(rb.id) + "_";
    os << ',' << p << "x_m," << p << "y_m," << p << "heading_rad," << p << "v_mps," << p << "w_radps," << p
       << "left_mps," << p << "right_mps," << p << "mode";
  }
  os << ",leader_speed_mps,ref_x_m,ref_y_m,ref_heading_rad,track_e1_m,track_e2_m,track_e3_rad";
  for (const auto& c : cols) {
    const std::string p = "f" + std::to_string(c.id) + "_";
    os << ',' << p << "error_m," << p << "target_x_m," << p << "target_y_m";
    for (int l : c.leaders) os << ',' << p << "l" << l << "_m," << p << "l" << l << "_set_m";
    if (c.psi) os << ',' << p << "psi_rad," << p << "psi_set_rad";
  }
  os << '\n';
  // Sized for wide cells (%.9g: 16 characters at most) from the start, not grown by doubling copies (an
  // estimate: a longer text just grows). Pages never written are never touched.
  const std::vector<const Sample*> rows = csv_rows(r.samples, rate_hz);
  const auto columns = static_cast<std::size_t>(std::count(os.view().begin(), os.view().end(), ',')) + 1;
  os.reserve(os.size() + rows.size() * columns * 17);
  for (const Sample* row : rows) {
    const Sample& s = *row;
    os << s.t_s;
    for (const auto& rb : s.robots)
      os << ',' << rb.truth.x_m << ',' << rb.truth.y_m << ',' << rb.truth.heading_rad << ',' << rb.applied.v_mps << ','
         << rb.applied.w_radps << ',' << rb.left_mps << ',' << rb.right_mps << ',' << control::to_string(rb.mode);
    os << ',' << (s.leader_speed_mps.empty() ? 0.0 : s.leader_speed_mps[0]);
    if (s.reference && s.tracking) {
      os << ',' << s.reference->pose.x_m << ',' << s.reference->pose.y_m << ',' << s.reference->pose.heading_rad << ','
         << s.tracking->along_m << ',' << s.tracking->lateral_m << ',' << s.tracking->heading_rad;
    } else {
      os << ",,,,,,";
    }
    // A follower not in a formation at this instant, or not following that leader now: empty cells.
    for (const auto& c : cols) {
      const auto it =
          std::find_if(s.followers.begin(), s.followers.end(), [&](const Sample::Follower& f) { return f.id == c.id; });
      if (it == s.followers.end()) {
        os << ",,,";
      } else {
        os << ',' << it->error_m << ',' << it->target.x() << ',' << it->target.y();
      }
      for (int l : c.leaders) {
        std::size_t k = it == s.followers.end() ? 0 : it->leaders.size();
        if (it != s.followers.end())
          k = static_cast<std::size_t>(std::find(it->leaders.begin(), it->leaders.end(), l) - it->leaders.begin());
        if (it != s.followers.end() && k < it->leaders.size()) {
          os << ',' << it->l_m[k] << ',' << it->l_set_m[k];
        } else {
          os << ",,";
        }
      }
      if (c.psi) {
        if (it != s.followers.end() && it->l_set_m.size() == 1) {
          os << ',' << it->psi_rad << ',' << it->psi_set_rad;
        } else {
          os << ",,";
        }
      }
    }
    os << '\n';
  }
  return std::move(os).str();
}

json goal_of(const control::LeaderTask& task) {
  if (const auto* g = std::get_if<control::GoalTask>(&task)) return {g->goal.x(), g->goal.y()};
  return nullptr;
}

std::string scene_json(const Scenario& sc) {
  json j;
  j["name"] = sc.name;
  j["scenario_file"] = sc.file;
  j["leader_id"] = sc.groups[0].leader_id;
  j["body_radius_m"] = sc.body_radius_m;
  j["offset_d_m"] = sc.control.robot.offset_d_m;
  j["safety_distance_m"] =
      sc.control.robot.safety.enabled ? json(sc.control.robot.safety.safety_distance_m) : json(nullptr);
  j["formation"] = sc.groups[0].formation_name;
  json robots = json::array();
  for (const auto& r : sc.robots)
    robots.push_back({{"id", r.id}, {"start", {r.start.x_m, r.start.y_m, r.start.heading_rad}}});
  j["robots"] = robots;
  json obstacles = json::array();
  const auto& a = sc.control.leader.avoidance;
  for (const auto& o : sc.obstacles)
    obstacles.push_back({{"center_m", {o.center.x(), o.center.y()}},
                         {"radius_m", o.radius_m},
                         {"safety_radius_m", a.robot_radius_m + o.radius_m + a.delta_m}});
  j["obstacles"] = obstacles;
  j["goal_m"] = goal_of(sc.groups[0].task);
  if (const auto* p = std::get_if<control::PolylineReference>(&sc.groups[0].task)) {
    json w = json::array();
    for (const auto& v : p->waypoints()) w.push_back({v.x(), v.y()});
    j["waypoints_m"] = w;
  }
  json groups = json::array();
  json followers = json::array();
  for (const auto& g : sc.groups) {
    groups.push_back(
        {{"name", g.name}, {"leader_id", g.leader_id}, {"goal_m", goal_of(g.task)}, {"formation", g.formation_name}});
    if (!g.formation) continue;
    for (const auto& f : g.formation->followers)
      followers.push_back({{"id", f.id},
                           {"law", std::holds_alternative<control::LPsiSpec>(f.law) ? "lpsi" : "ll"},
                           {"leaders", f.leaders()}});
  }
  j["groups"] = groups;
  j["followers"] = followers;
  json events = json::array();
  for (const auto& e : sc.events)
    events.push_back({{"at_s", e.at_s},
                      {"group", e.group},
                      {"formation", e.formation ? json(e.formation_name) : json(nullptr)},
                      {"goal_m", e.task ? goal_of(*e.task) : json(nullptr)}});
  j["events"] = events;
  return j.dump(2) + "\n";
}

}  // namespace

std::string metrics_json(const Scenario& sc, const Metrics& m) {
  json j;
  j["scenario"] = sc.name;
  j["goal_reached"] = m.goal_reached;
  j["time_to_goal_s"] = opt(m.time_to_goal_s);
  j["final_goal_error_m"] = opt(m.final_goal_error_m);
  j["tracking_rms_error_m"] = opt(m.tracking_rms_error_m);
  j["tracking_max_error_m"] = opt(m.tracking_max_error_m);
  j["tracking_max_heading_error_rad"] = opt(m.tracking_max_heading_error_rad);
  j["formation_settle_time_s"] = opt(m.formation_settle_time_s);
  j["formation_rms_error_m"] = opt(m.formation_rms_error_m);
  j["formation_max_error_m"] = opt(m.formation_max_error_m);
  j["formation_rms_moving_error_m"] = opt(m.formation_rms_moving_error_m);
  j["formation_rms_by_depth_m"] = m.formation_rms_by_depth_m;
  json reach = json::array();
  for (const auto& b : m.formation_rms_by_reach_m)
    reach.push_back({{"from_m", b.from_m},
                     {"to_m", b.from_m + Metrics::kReachBinM},
                     {"rms_m", b.rms_m},
                     {"followers", b.followers}});
  j["formation_rms_by_reach_m"] = reach;
  j["scoring_start_s"] = sc.scoring.start_s;
  j["min_obstacle_clearance_m"] = num(m.min_obstacle_clearance_m);
  j["min_leader_obstacle_clearance_m"] = num(m.min_leader_obstacle_clearance_m);
  j["min_robot_separation_m"] = num(m.min_robot_separation_m);
  j["collisions"] = m.collisions;
  j["robot_obstacle_collisions"] = m.robot_obstacle_collisions;
  j["robot_robot_collisions"] = m.robot_robot_collisions;
  j["leader_unreachable"] = m.leader_unreachable;
  j["deadlock_recoveries"] = m.deadlock_recoveries;
  j["infeasible_stall_recoveries"] = m.infeasible_stall_recoveries;
  j["longest_stall_s"] = m.longest_stall_s;
  j["longest_stall_robot"] = m.longest_stall_robot ? json(*m.longest_stall_robot) : json(nullptr);
  j["leader_stalls"] = m.leader_stalls;
  j["rejected_pose_jumps"] = m.rejected_pose_jumps;
  j["rejected_neighbour_jumps"] = m.rejected_neighbour_jumps;
  j["clock_outliers"] = m.clock_outliers;
  json stuck = json::array();
  for (const auto& r : m.stuck_robots)
    stuck.push_back({{"id", r.id}, {"from_s", r.from_s}, {"longest_s", r.longest_s}});
  j["stuck_robots"] = stuck;
  j["safety_filter"] = sc.control.robot.safety.enabled;
  j["safety_distance_m"] = sc.control.robot.safety.safety_distance_m;
  j["simulated_s"] = m.simulated_s;
  json f = json::array();
  for (const auto& pf : m.followers)
    f.push_back({{"id", pf.id}, {"rms_error_m", pf.rms_error_m}, {"max_error_m", pf.max_error_m}});
  j["followers"] = f;
  json groups = json::array();
  for (std::size_t i = 0; i < m.groups.size(); ++i) {
    const auto& g = m.groups[i];
    groups.push_back({{"name", i < sc.groups.size() ? sc.groups[i].name : std::string()},
                      {"leader_id", g.leader_id},
                      {"goal_reached", g.goal_reached},
                      {"time_to_goal_s", opt(g.time_to_goal_s)},
                      {"final_goal_error_m", opt(g.final_goal_error_m)},
                      {"formation_rms_error_m", opt(g.formation_rms_error_m)},
                      {"formation_max_error_m", opt(g.formation_max_error_m)}});
  }
  j["groups"] = groups;
  return j.dump(2) + "\n";
}

std::string write_report(const std::string& dir, const Scenario& sc, const Result& r, double csv_rate_hz) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return "cannot create " + dir + ": " + ec.message();
  const std::filesystem::path d(dir);
  for (const auto& [name, content] :
       {std::pair<const char*, std::string>{"trajectories.csv", trajectories_csv(sc, r, csv_rate_hz)},
        {"scene.json", scene_json(sc)},
        {"metrics.json", metrics_json(sc, r.metrics)}}) {
    const std::string err = write_atomically(d / name, content);
    if (!err.empty()) return err;
  }
  return {};
}

}  // namespace jetswarm::sim

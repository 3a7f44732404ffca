#include "jetswarm/dashboard/live_state.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>

#include "jetswarm/delivery/tracker.hpp"
#include "jetswarm/model/formation_command.hpp"

namespace jetswarm::dashboard {

using nlohmann::json;

namespace {

json pose_json(double x, double y, double h) { return {{"x_m", x}, {"y_m", y}, {"heading_rad", h}}; }

// As many groups as a robot keeps tasks for (docs/PROTOCOL.md 4a); a command of one more is not shown.
constexpr std::size_t kMaxGroups = 64;
// Brokers whose stats are kept apart (a standby pair is two).
constexpr std::size_t kMaxBrokers = 8;
template <class Map>
bool keep_group(const Map& m, const std::string& group) {
  return m.size() < kMaxGroups || m.count(group) != 0U;
}

json goal_json(const bus::GoalCmd& g) {
  return {{"seq", g.seq}, {"x_m", g.x_m}, {"y_m", g.y_m}, {"speed_mps", g.speed_mps}, {"group", g.group}};
}
json path_json(const bus::PathCmd& p) {
  json wps = json::array();
  for (const auto& w : p.waypoints) wps.push_back({w.x_m, w.y_m});
  return {{"seq", p.seq}, {"waypoints", wps}, {"speed_mps", p.speed_mps}, {"group", p.group}};
}

json formation_json(const bus::FormationCmd& cmd, const std::vector<int>& seen, const std::map<int, Pose2>& pose_of,
                    double d) {
  json f = {{"seq", cmd.seq},
            {"group", cmd.group},
            {"leader_id", cmd.leader_id},
            {"preset", cmd.preset},
            {"spacing_m", cmd.spacing_m}};
  // The preset's robots as the firmware takes them (RobotApp::apply_formation): a group's or a
  // formation naming its members, those in order; else (1.x) every robot seen, by id.
  std::vector<int> robots = seen;
  if (!cmd.members.empty() || !cmd.group.empty()) robots.assign(cmd.members.begin(), cmd.members.end());
  const auto expanded = model::to_formation(cmd, robots, d);
  json setpoints = json::array();
  json distances = json::array();
  if (expanded && pose_of.count(expanded->leader_id) != 0U) {
    for (const auto& p : model::set_points(*expanded, pose_of.at(expanded->leader_id), d)) {
      setpoints.push_back({{"id", p.id}, {"x_m", p.axle_m.x()}, {"y_m", p.axle_m.y()}, {"leaders", p.leaders}});
      // Measured as control does: from each leader's axle centre to the follower's offset point.
      const auto self = pose_of.find(p.id);
      for (std::size_t k = 0; k < p.leaders.size() && k < p.set_m.size(); ++k) {
        json dj = {{"follower", p.id}, {"leader", p.leaders[k]}, {"set_m", p.set_m[k]}, {"l_m", nullptr}};
        const auto lp = pose_of.find(p.leaders[k]);
        if (self != pose_of.end() && lp != pose_of.end())
          dj["l_m"] = (self->second.offset_point(d) - lp->second.position()).norm();
        distances.push_back(dj);
      }
    }
  }
  f["setpoints"] = setpoints;
  f["distances"] = distances;
  return f;
}

// Each camera heard: its clock offset on the dashboard's clock, frames refused by it, and sightings fusion refused
// because another camera saw the robot elsewhere (bus/clock_sync.hpp, bus/fusion.hpp).
json cameras_json(const bus::CameraClocks& clocks, const bus::PoseFusion& fusion) {
  json cameras = json::array();
  for (const auto& [cam, clock] : clocks.clocks()) {
    const auto refused = fusion.disagreements().find(cam);
    const auto offset = clock.offset_s();
    cameras.push_back({{"id", cam},
                       {"clock_offset_s", offset ? json(*offset) : json(nullptr)},
                       {"clock_outliers", clock.outliers()},
                       {"disagreements", refused == fusion.disagreements().end() ? 0 : refused->second}});
  }
  return cameras;
}

// A robot's state as the page shows it, `age_s` since it arrived.
void add_state(json& r, const bus::RobotState& s, double age_s, const LiveOptions& options) {
  r["state_age_s"] = age_s;
  r["link"] = age_s < options.link_stale_after_s ? "ok" : age_s < options.link_lost_after_s ? "stale" : "lost";
  r["mode"] = bus::to_string(s.mode);
  r["v_mps"] = s.v_mps;
  r["w_radps"] = s.w_radps;
  r["pose_age_s"] = s.pose_age_s;
  r["battery_v"] = s.battery_v ? json(*s.battery_v) : json(nullptr);
  r["last_error"] = s.last_error;
  r["group"] = s.group ? json(*s.group) : json(nullptr);  // null: in no group (idle)
  r["firmware_version"] = s.firmware_version;
  r["loop_period_max_s"] = s.loop_period_max_s;
  r["loop_overruns"] = s.loop_overruns;
  r["echoed"] = {{"formation", s.echoed.formation}, {"goal", s.echoed.goal},   {"path", s.echoed.path},
                 {"params", s.echoed.params},       {"estop", s.echoed.estop}, {"external", s.echoed.external}};
  // The external task (a user's own controller): how old its newest velocity step is (null: none, or not in it).
  r["command_age_s"] = s.command_age_s ? json(*s.command_age_s) : json(nullptr);
}

}  // namespace

double next_stream_deadline(double deadline_s, double start_s, double period_s) {
  return start_s - deadline_s < period_s ? deadline_s + period_s : start_s + period_s;
}

LiveState::LiveState(LiveOptions options) : options_(options) {}

void LiveState::apply(const bus::Message& message, double now_s) {
  {
    std::lock_guard lock(mutex_);
    if (const auto* p = std::get_if<bus::Poses>(&message)) {
      take_poses(*p, now_s);
    } else if (const auto* s = std::get_if<bus::RobotState>(&message)) {
      auto& e = robots_[s->id];
      e.state = *s;
      engages_.on_state(*s);
      e.state_rx_s = now_s;
    } else if (const auto* o = std::get_if<bus::Obstacles>(&message)) {
      obstacles_ = *o;
      obstacles_->circles = obstacle_fusion_.take(*o);  // each camera's complete list, merged
    } else if (const auto* f = std::get_if<bus::FormationCmd>(&message)) {
      if (keep_group(formations_, f->group)) {
        formations_[f->group] = *f;
        newest_formation_ = f->group;
      }
    } else if (const auto* g = std::get_if<bus::GoalCmd>(&message)) {
      if (!goal_ || goal_->seq != g->seq) task_ = "goal";  // a replay of the same goal is not news
      goal_ = *g;
      if (keep_group(tasks_, g->group)) {
        auto& t = tasks_[g->group];
        if (!t.goal || t.goal->seq != g->seq) t.task = "goal";
        t.goal = *g;
      }
    } else if (const auto* path = std::get_if<bus::PathCmd>(&message)) {
      if (!path_ || path_->seq != path->seq) task_ = "path";
      path_ = *path;
      if (keep_group(tasks_, path->group)) {
        auto& t = tasks_[path->group];
        if (!t.path || t.path->seq != path->seq) t.task = "path";
        t.path = *path;
      }
    } else if (const auto* params = std::get_if<bus::ParamsCmd>(&message)) {
      params_ = *params;
    } else if (const auto* e = std::get_if<bus::EstopCmd>(&message)) {
      estop_ = *e;
      engages_.on_estop(*e);
    } else if (const auto* b = std::get_if<bus::BrokerStats>(&message)) {
      // Kept apart by broker (a standby pair publishes two), at most kMaxBrokers: more would be a stray publisher.
      if (brokers_.size() < kMaxBrokers || brokers_.count(b->broker_id) != 0U) brokers_[b->broker_id] = {*b, now_s};
    } else {
      return;  // not shown
    }
    refresh_estop(now_s);
    ++version_;
    ++applied_;
  }
  changed_.notify_all();
}

void LiveState::set_commands_json(std::string json_text) {
  {
    std::lock_guard lock(mutex_);
    if (json_text == commands_json_) return;
    commands_json_ = std::move(json_text);
    ++version_;
  }
  changed_.notify_all();
}

std::uint64_t LiveState::version() const {
  std::lock_guard lock(mutex_);
  return version_;
}

Snapshot LiveState::snapshot(double now_s) {
  std::lock_guard lock(mutex_);
  if (refresh_estop(now_s)) ++version_;  // a robot gone silent can end an e-stop in force
  if (!cached_.json || cached_.version != version_)
    cached_ = {version_, std::make_shared<const std::string>(make_json(now_s)), estop_word_};
  return cached_;
}

EstopWord LiveState::estop_word(double now_s) {
  std::lock_guard lock(mutex_);
  if (refresh_estop(now_s)) ++version_;
  return estop_word_;
}

// Engaged while an engage is in force in the brokers' merged words or in a live robot's state (docs/PROTOCOL.md
// 4b): the last word heard may be a resume that left robots stopped. A robot that went silent does not count.
bool LiveState::refresh_estop(double now_s) {
  std::optional<EstopValues> values;
  if (estop_) {
    std::size_t in_force = engages_.brokers_in_force();
    for (const auto& [id, e] : robots_)
      if (e.state && now_s - e.state_rx_s < options_.link_lost_after_s) in_force += e.state->estop_engages.size();
    values = EstopValues{estop_->seq, in_force};
  }
  if (values == estop_values_) return false;
  estop_values_ = values;
  const std::uint64_t version = estop_word_.version + 1;
  const json word = values ? json{{"seq", values->seq},
                                  {"engaged", values->engages > 0},
                                  {"engages", values->engages},
                                  {"version", version}}
                           : json(nullptr);
  estop_word_ = {version, word.dump()};
  return true;
}

StreamVersions LiveState::wait_newer(StreamVersions after, double timeout_s, bool state_too) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] {
    return stopped_ || estop_word_.version > after.estop || (state_too && version_ > after.state);
  });
  return {version_, estop_word_.version};
}

std::uint64_t LiveState::wait_newer(std::uint64_t after, double timeout_s) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return stopped_ || version_ > after; });
  return version_;
}

void LiveState::stop() {
  {
    std::lock_guard lock(mutex_);
    stopped_ = true;
  }
  changed_.notify_all();
}

bool LiveState::stopped() const {
  std::lock_guard lock(mutex_);
  return stopped_;
}

std::vector<int> LiveState::known_robots() const {
  std::lock_guard lock(mutex_);
  std::vector<int> ids;
  for (const auto& [id, e] : robots_) ids.push_back(id);
  return ids;
}

bus::EstopCmd LiveState::resume() const {
  std::lock_guard lock(mutex_);
  return engages_.resume();
}

std::vector<int> LiveState::live_robots(double now_s) const {
  std::lock_guard lock(mutex_);
  std::vector<int> ids;
  for (const auto& [id, e] : robots_)
    if (e.state && now_s - e.state_rx_s < options_.link_lost_after_s) ids.push_back(id);
  return ids;
}

std::vector<int> LiveState::expected_for(const bus::Message& command, double now_s) const {
  if (const auto* f = std::get_if<bus::FormationCmd>(&command)) {
    const auto members = bus::group_members(*f);
    if (!members.empty()) return {members.begin(), members.end()};
  }
  std::lock_guard lock(mutex_);
  std::vector<int> ids;
  for (const auto& [id, e] : robots_)
    if (e.state && now_s - e.state_rx_s < options_.link_lost_after_s && delivery::discovers(command, *e.state))
      ids.push_back(id);
  return ids;
}

std::uint64_t LiveState::messages_applied() const {
  std::lock_guard lock(mutex_);
  return applied_;
}

void LiveState::take_poses(const bus::Poses& p, double now_s) {
  poses_ = p;
  // Stamps on this clock first, per camera as the robots map them: a camera 1 h ahead would otherwise hold every
  // other camera's sightings out of the fusion window (its outliers the robots refuse: not fused here either).
  const auto local = clocks_.to_local(p.camera_id, p.capture_time_s, now_s);
  if (!local) return;
  bus::Poses frame = p;
  frame.capture_time_s = *local;
  // One pose per robot however many cameras see it (bus/fusion.hpp); a robot this camera lost but another
  // sees is not touched by this frame.
  for (const auto& f : fusion_.take(frame)) {
    auto& e = robots_[f.pose.id];
    e.pose = f.pose;
    e.pose_rx_s = now_s;
  }
}

std::string LiveState::make_json(double now_s) const {
  json j;
  j["t_s"] = now_s;
  j["version"] = version_;
  j["offset_d_m"] = options_.offset_d_m;
  j["safety_margin_m"] = options_.safety_margin_m;
  std::vector<int> seen;
  std::map<int, Pose2> pose_of;  // the newest camera pose of each robot, else its own estimate
  add_robots(j, now_s, seen, pose_of);
  json obstacles = json::array();
  if (obstacles_)
    for (const auto& c : obstacles_->circles)
      obstacles.push_back({{"x_m", c.x_m}, {"y_m", c.y_m}, {"radius_m", c.radius_m}});
  j["obstacles"] = obstacles;
  add_commands(j, seen, pose_of);
  add_brokers(j, now_s);
  j["cameras"] = cameras_json(clocks_, fusion_.poses());
  j["commands"] = json::parse(commands_json_, nullptr, false);
  // A robot's last_error is free text: never let a byte that is not UTF-8 break the stream.
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

void LiveState::add_robots(json& j, double now_s, std::vector<int>& seen, std::map<int, Pose2>& pose_of) const {
  json robots = json::array();
  for (const auto& [id, e] : robots_) {
    json r;
    r["id"] = id;
    if (e.pose) {
      r["pose"] = pose_json(e.pose->x_m, e.pose->y_m, e.pose->heading_rad);
      r["lost"] = e.pose->lost;
      r["pose_rx_age_s"] = now_s - e.pose_rx_s;
      pose_of[id] = {e.pose->x_m, e.pose->y_m, e.pose->heading_rad};
      seen.push_back(id);
    } else if (e.state) {
      r["pose"] = pose_json(e.state->pose.x_m, e.state->pose.y_m, e.state->pose.heading_rad);
      r["lost"] = true;
      pose_of[id] = e.state->pose;
    }
    if (e.state)
      add_state(r, *e.state, now_s - e.state_rx_s, options_);
    else
      r["link"] = "none";
    robots.push_back(r);
  }
  j["robots"] = robots;
}

// The commands as last seen: goal, path, tasks, e-stop, params and formations.
void LiveState::add_commands(json& j, const std::vector<int>& seen, const std::map<int, Pose2>& pose_of) const {
  // The newest goal and path of all, and each group's own ("tasks", by group name).
  j["goal"] = goal_ ? goal_json(*goal_) : json(nullptr);
  j["path"] = path_ ? path_json(*path_) : json(nullptr);
  j["task"] = task_;
  json tasks = json::array();
  for (const auto& [group, t] : tasks_)
    tasks.push_back({{"group", group},
                     {"task", t.task},
                     {"goal", t.goal ? goal_json(*t.goal) : json(nullptr)},
                     {"path", t.path ? path_json(*t.path) : json(nullptr)}});
  j["tasks"] = tasks;
  j["estop"] = json::parse(estop_word_.json);  // brought up to date by snapshot() (refresh_estop)
  if (params_) {
    json p = json::object();
    for (const auto& kv : params_->params) p[kv.key] = kv.value;
    j["params"] = {{"seq", params_->seq}, {"values", p}};
  } else {
    j["params"] = nullptr;
  }
  // Each group's newest formation ("formations", by group name): its set points around its leader as
  // it stands now, and each follower's distances to its leaders against their set points (what the
  // page plots). "formation": the newest of them, whatever its group.
  json formations = json::array();
  j["formation"] = nullptr;
  for (const auto& [group, cmd] : formations_) {
    formations.push_back(formation_json(cmd, seen, pose_of, options_.offset_d_m));
    if (newest_formation_ && *newest_formation_ == group) j["formation"] = formations.back();
  }
  j["formations"] = formations;
}

// "brokers": each broker's stats, by broker_id; "broker": the one heard last (as before 2.2, one broker).
void LiveState::add_brokers(json& j, double now_s) const {
  j["brokers"] = json::array();
  j["broker"] = nullptr;
  double newest_rx_s = -1e300;
  for (const auto& [id, seen_broker] : brokers_) {
    const auto& b = seen_broker.stats;
    double rate = 0.0;
    for (const auto& t : b.topics) rate += t.messages_per_s;
    j["brokers"].push_back({{"id", id},
                            {"uptime_s", b.uptime_s},
                            {"subscribers", b.subscribers},
                            {"publishers", b.publishers},
                            {"messages_per_s", rate},
                            {"age_s", now_s - seen_broker.rx_s}});
    if (seen_broker.rx_s > newest_rx_s) {
      newest_rx_s = seen_broker.rx_s;
      j["broker"] = j["brokers"].back();
    }
  }
}

}  // namespace jetswarm::dashboard

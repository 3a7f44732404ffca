#include "jetswarm/fw/robot_app.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <cmath>

#include "jetswarm/model/formation_command.hpp"

namespace jetswarm::fw {

namespace {

// d.norm() > limit, bit for bit, without the square root when d lies well inside (most poses, at every entry
// a robot reads): sqrt is correctly rounded and monotonic, so a squared norm below limit^2 by more than the
// rounding of limit^2 has a norm of at most limit. Tiny, huge or NaN values take the root.
bool longer_than(const Vec2& d, double limit) {
  if (limit > 1e-150 && d.squaredNorm() < limit * limit * (1.0 - 1e-12)) return false;
  return d.norm() > limit;
}

}  // namespace

RobotApp::RobotApp(RobotAppConfig config)
    : config_(std::move(config)),
      log_(config_.logger ? config_.logger : spdlog::default_logger()),
      controller_(config_.id, config_.control.robot, config_.control.leader, config_.control.gains) {
  controller_.set_formation(control::Formation{-1, {}});  // no role until the operator sets a formation
  const bus::EngageId start = config_.start_engage != 0 ? config_.start_engage : bus::new_engage_id();
  estop_latch_.engage(start);
  log_->info("e-stopped at start (engage {:016x}): waiting for a resume that names it", start);
}

ClockSync& RobotApp::clock_for(std::uint16_t camera) {
  return clocks_.try_emplace(camera, config_.clock).first->second;
}

std::uint64_t RobotApp::clock_outliers() const {
  std::uint64_t n = 0;
  for (const auto& [camera, clock] : clocks_) n += clock.outliers();
  return n;
}

void RobotApp::on_message(const bus::Message& message, double now_s) {
  if (const auto* p = std::get_if<bus::Poses>(&message)) {
    auto& clock = clock_for(p->camera_id);
    if (!clock.observe(p->capture_time_s, now_s)) {
      if (clock.outliers() % 100 == 1)
        log_->warn(
            "poses of camera {} stamped {:.3f} refused: the capture clock is far from its recent offset ({} so far)",
            p->camera_id, p->capture_time_s, clock.outliers());
      return;
    }
    const double capture = clock.to_local(p->capture_time_s);
    for (const auto& r : p->robots) take_pose(r, p->camera_id, capture, now_s);
    forget_unseen(now_s);
  } else if (const auto* s = std::get_if<bus::RobotState>(&message)) {
    if (s->id == config_.id) return;
    auto& n = neighbour(s->id);
    n.applied = {s->v_mps, s->w_radps};
    n.state_time_s = now_s;  // the sender's clock is not ours: freshness is judged on arrival
    // Right of way between groups, as of this state (after this robot changes group, as of the next one).
    n.right_of_way = group_ && s->group && control::has_right_of_way(*s->group, *group_);
  } else if (const auto* o = std::get_if<bus::Obstacles>(&message)) {
    take_obstacles(*o, now_s);
  } else if (const auto* f = std::get_if<bus::FormationCmd>(&message)) {
    on_formation(*f, now_s);
  } else if (const auto* g = std::get_if<bus::GoalCmd>(&message)) {
    on_group_command(g->group, message, now_s);
  } else if (const auto* path = std::get_if<bus::PathCmd>(&message)) {
    on_group_command(path->group, message, now_s);
  } else if (const auto* params = std::get_if<bus::ParamsCmd>(&message)) {
    on_group_command(params->group, message, now_s);
  } else if (const auto* e = std::get_if<bus::EstopCmd>(&message)) {
    on_estop(*e);
  } else if (const auto* x = std::get_if<bus::ExternalCmd>(&message)) {
    on_external(*x, now_s);
  } else if (const auto* v = std::get_if<bus::VelocityCmd>(&message)) {
    bus::VelocityFor mine{v->source, v->seq, v->stamp_s, v->kind, std::nullopt};
    for (const auto& entry : v->entries)
      if (entry.id == config_.id) mine.entry = entry;
    on_velocity(mine, now_s);
  }
}

void RobotApp::take_obstacles(const bus::Obstacles& o, double now_s) {
  // The decoder refuses such a list at the bus; this is for a caller that builds one (a simulator). The
  // camera's last list stays (latched lists are replayed: one log line a second at most).
  const std::string source = "obstacles of camera " + std::to_string(o.camera_id);
  if (o.circles.size() > bus::kMaxObstacles) {
    const std::string why = source + " refused: " + std::to_string(o.circles.size()) + " circles, at most " +
                            std::to_string(bus::kMaxObstacles);
    set_error(source, why);
    ++obstacles_refused_;
    if (!obstacles_refused_logged_s_ || now_s - *obstacles_refused_logged_s_ >= 1.0) {
      log_->error("{} ({} refused so far)", why, obstacles_refused_);
      obstacles_refused_logged_s_ = now_s;
    }
    return;
  }
  clear_error(source);
  obstacle_lists_[o.camera_id] = o.circles;  // each camera's complete list; an empty one clears it
  obstacles_changed_ = true;
}

bool RobotApp::obstacle_cull_due() const {
  if (obstacles_changed_) return true;
  if (!self_) return false;
  return !culled_at_ || (self_->pose.position() - *culled_at_).norm() > kObstacleRecull_m;
}

void RobotApp::cull_obstacles() {
  // Once per list and per kObstacleRecull_m moved, not per step: the limit cycle merges its obstacles at
  // every step (quadratic in their number), and 10 000 far-away circles left 1.8 steps a second.
  obstacles_changed_ = false;
  obstacles_.clear();
  culled_at_.reset();
  if (!self_) return;  // nothing to measure from: without an own pose control stops (stale) and reads none
  ++obstacle_culls_;
  culled_at_ = self_->pose.position();
  const auto& robot = config_.control.robot;
  // The estimate control steers by runs ahead of the pose by up to max_prediction_s at up to twice the top
  // speed (the wheel-bias margin of needed_radius_m); the robot may move kObstacleRecull_m before the next cull.
  const double drift = 2.0 * robot.max_wheel_speed_mps * (robot.max_prediction_s + robot.pose_timeout_s);
  const double reach = control::obstacle_reach_m(config_.control.leader.avoidance, robot.safety, footprint_m_) + drift +
                       kObstacleRecull_m;
  near_lists_.resize(obstacle_lists_.size());
  std::size_t k = 0;
  for (const auto& [camera, list] : obstacle_lists_) {
    auto& near = near_lists_[k++];
    near.clear();
    for (const auto& c : list)
      if ((Vec2(c.x_m, c.y_m) - *culled_at_).norm() - c.radius_m <= reach) near.push_back(c);
  }
  // Merged after the cull: one circle per obstacle seen by several cameras (bus/fusion.hpp).
  for (const auto& c : bus::merge_obstacles(near_lists_)) obstacles_.push_back({{c.x_m, c.y_m}, c.radius_m});
}

control::NeighbourInput& RobotApp::neighbour(std::uint16_t id) {
  const std::size_t before = neighbours_.size();
  auto& n = *neighbours_.find_or_add(id);  // a uint16: always in the table's range
  if (neighbours_.size() != before) n.id = id;
  return n;
}

void RobotApp::take_pose(const bus::RobotPose& r, std::uint16_t camera, double capture, double now_s) {
  Seen& seen = *seen_.find_or_add(r.id);  // a uint16: always in the table's range
  seen.last_seen_s = now_s;
  // One pose per robot however many cameras see it: this sighting fused with the other cameras' recent ones,
  // stamped with their weighted capture time (one camera: the sighting as it is). Flagged lost: nothing new
  // (keep the last pose and let it age).
  const auto refused_before = fusion_.disagreements_total();
  const auto fused = fusion_.take(camera, r, capture);
  if (fusion_.disagreements_total() != refused_before) log_disagreement(r.id, camera);
  if (!fused || fused->pose.lost) return;  // disagreeing cameras, none chosen: as a lost sighting
  const control::PoseStamped stamped{{fused->pose.x_m, fused->pose.y_m, fused->pose.heading_rad},
                                     fused->capture_time_s};
  auto& n = neighbour(r.id);
  if (jumped(n, seen.jumps_in_row, stamped)) return;
  if (r.id == config_.id) self_ = stamped;
  n.pose = stamped;
}

bool RobotApp::jumped(const control::NeighbourInput& last, int& in_row, const control::PoseStamped& p) {
  // Jumps larger than v dt + 3 sigma are refused (DESIGN 4), at most twice in a row (a jump seen three times
  // is real): the own pose at this robot's top speed, another robot's at twice it (what needed_radius_m
  // assumes of every robot). One wrong frame of a camera moves neither this robot nor what it steers by: a
  // follower drove a step towards its leader's 1 m jump (swarm-sim run, a camera fault injected).
  const bool own = last.id == config_.id;
  if (last.pose && in_row < 2) {
    const double dt = std::max(p.capture_time_s - last.pose->capture_time_s, 0.0);
    const double v = config_.control.robot.max_wheel_speed_mps * (own ? 1.0 : 2.0);
    if (longer_than(p.pose.position() - last.pose->pose.position(), v * dt + 3.0 * config_.pose_gate_sigma_m)) {
      ++in_row;
      ++(own ? rejected_jumps_ : rejected_neighbour_jumps_);
      return true;
    }
  }
  in_row = 0;
  return false;
}

void RobotApp::log_disagreement(int robot, std::uint16_t camera) const {
  // Rate-limited as the clock outliers: the 1st, 101st, ... refusal, with every camera's count so far.
  if (fusion_.disagreements_total() % 100 != 1) return;
  std::string counts;
  for (const auto& [cam, n] : fusion_.disagreements()) counts += fmt::format(" camera {}: {}", cam, n);
  log_->warn(
      "robot {}: cameras' sightings more than {:.2f} m (+ motion) apart, camera {}'s frame: not blended "
      "(refused so far:{})",
      robot, bus::kDisagree_m, camera, counts);
}

double RobotApp::needed_radius_m() const {
  const auto& robot = config_.control.robot;
  const double v = 2.0 * robot.max_wheel_speed_mps;  // margin: the wheel-bias estimate scales what is performed
  const double drift = v * (robot.max_prediction_s + robot.pose_timeout_s) + 0.05;
  const double filter = control::robot_cutoff_m(robot.safety) + 2.0 * robot.safety.projection_d_m + drift;
  // A group's leader also sees other groups' robots as far as it yields to them (right_of_way.hpp).
  if (group_ && controller_.is_leader()) return std::max(filter, robot.yield.range_m + drift);
  return filter;
}

bool RobotApp::needs_pose(int id, double x_m, double y_m, const std::optional<Vec2>& self_in_message) const {
  if (id == config_.id || std::binary_search(formation_ids_.begin(), formation_ids_.end(), id)) return true;
  if (!self_ && !self_in_message) return true;  // nothing to measure from: read them all
  const Vec2 seen(x_m, y_m);
  const double r2 = needed_radius_m() * needed_radius_m();
  // Near the pose control may keep (the last one) or take (this message's): either may be the one used.
  // NaN or out-of-range positions compare far; such an entry is never used, so never checked.
  const auto near = [&](const Vec2& self) { return (seen - self).squaredNorm() <= r2; };
  return (self_ && near(self_->pose.position())) || (self_in_message && near(*self_in_message));
}

Result<void, bus::DecodeError> RobotApp::on_poses(bus::PosesView& poses, double now_s) {
  // First read and check every entry used, changing nothing, so a malformed one refuses the message whole.
  std::optional<Vec2> self_in_message;
  for (std::size_t i = 0; i < poses.size(); ++i)
    if (poses.id(i) == config_.id) {
      auto own = poses.pose(i);
      if (!own) return own.error();
      self_in_message = Vec2(own->x_m, own->y_m);
      break;
    }
  needed_.clear();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const auto [x, y] = poses.raw_position(i);
    if (!needs_pose(poses.id(i), x, y, self_in_message)) continue;
    auto p = poses.pose(i);
    if (!p) return p.error();
    needed_.emplace_back(i, *p);
  }
  auto& clock = clock_for(poses.camera_id());
  if (!clock.observe(poses.capture_time_s(), now_s)) {
    if (clock.outliers() % 100 == 1)
      log_->warn(
          "poses of camera {} stamped {:.3f} refused: the capture clock is far from its recent offset ({} so far)",
          poses.camera_id(), poses.capture_time_s(), clock.outliers());
    return {};
  }
  const double capture = clock.to_local(poses.capture_time_s());
  // Entries in message order, as on_message takes them; one not read is no neighbour (too far to matter).
  auto next = needed_.begin();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (next != needed_.end() && next->first == i) {
      take_pose(next->second, poses.camera_id(), capture, now_s);
      ++next;
      continue;
    }
    const int id = poses.id(i);
    seen_.find_or_add(id)->last_seen_s = now_s;  // a uint16: always in the table's range
    if (auto* n = neighbours_.find(id)) n->pose.reset();
  }
  kept_capture_s_ = capture;
  kept_camera_ = poses.camera_id();
  kept_arrival_s_ = now_s;
  std::swap(kept_poses_, poses);
  forget_unseen(now_s);
  return {};
}

std::vector<int> RobotApp::state_ids_used() const {
  // Called after every poses: the entries read come in the message's order, an id order as vision sends
  // them, so a merge with the (sorted) formation's ids, not a sort of both.
  std::vector<int> read;
  read.reserve(needed_.size());
  for (const auto& [i, p] : needed_) read.push_back(p.id);
  if (!std::is_sorted(read.begin(), read.end())) std::sort(read.begin(), read.end());
  std::vector<int> ids(read.size() + formation_ids_.size());
  std::merge(read.begin(), read.end(), formation_ids_.begin(), formation_ids_.end(), ids.begin());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::erase(ids, config_.id);
  return ids;
}

void RobotApp::read_formation_poses() {
  // decode<Poses> took every entry in, so a robot that becomes this one's leader had its pose already:
  // the same here, from the message kept. A malformed entry (not read before) stays unknown.
  for (std::size_t i = 0; i < kept_poses_.size(); ++i) {
    const int id = kept_poses_.id(i);
    if (!std::binary_search(formation_ids_.begin(), formation_ids_.end(), id) || id == config_.id) continue;
    if (std::any_of(needed_.begin(), needed_.end(), [&](const auto& e) { return e.first == i; })) continue;
    auto p = kept_poses_.pose(i);
    if (!p || !seen_.contains(id)) continue;
    needed_.emplace_back(i, *p);
    take_pose(*p, kept_camera_, kept_capture_s_, kept_arrival_s_);
  }
}

void RobotApp::forget_unseen(double now_s) {
  // A robot no pose has mentioned for forget_robot_s is gone (or was a stray id): it leaves the preset
  // members and the neighbours, so it cannot take a formation slot or hold anyone back until a restart.
  const double forget_s = config_.control.forget_robot_s;
  seen_.erase_if([&](int id, const Seen& seen) {
    if (now_s - seen.last_seen_s <= forget_s) return false;
    log_->info("robot {} not seen for {:.0f} s: forgotten", id, now_s - seen.last_seen_s);
    neighbours_.erase(id);
    fusion_.forget(static_cast<std::uint16_t>(id));
    return true;  // its jump count goes with it
  });
  neighbours_.erase_if([&](int id, const control::NeighbourInput& n) {  // states alone, from robots no pose names
    return !seen_.contains(id) && (!n.state_time_s || now_s - *n.state_time_s > forget_s);
  });
}

std::vector<int> RobotApp::known_robots() const {
  std::vector<int> ids;
  for (const std::uint16_t id : seen_.ids()) ids.push_back(id);
  return ids;  // the table's order: sorted
}

void RobotApp::on_bus_connected() {
  if (!estop_word_due_) log_->info("bus connection made: stopped until a cmd/estop word comes");
  estop_word_due_ = true;
}

void RobotApp::on_estop(const bus::EstopCmd& e) {
  echoed_.estop = e.seq;
  estop_word_due_ = false;
  if (!estop_latch_.merge(e) || estop_latch_.engaged() == estop_) return;
  estop_ = estop_latch_.engaged();
  if (estop_) {
    log_->warn("e-stop ENGAGED (seq {}, {} engage(s) in force)", e.seq, estop_latch_.active().size());
    end_external("the e-stop");  // after the resume a user's script must ask again (docs/PROTOCOL.md 4c)
  } else
    log_->warn("e-stop released (resume seq {})", e.seq);
}

void RobotApp::on_formation(const bus::FormationCmd& f, double now_s) {
  // A formation defines its group: the robots it names are its members (docs/PROTOCOL.md, "Groups"). One that
  // names this robot makes it a member of f.group, leaving any other; one that redefines this robot's group
  // without it leaves it in no group (idle); any other group's is not this robot's business.
  const auto members = bus::group_members(f);
  const bool named = members.empty() || std::find(members.begin(), members.end(), config_.id) != members.end();
  if (!named) {
    if (group_ && *group_ == f.group) {
      log_->info("cmd/formation {} of group '{}' leaves this robot out: in no group now (idle)", f.seq, f.group);
      leave_group();
      echoed_.formation = f.seq;  // applied: the robot confirms it left
    }
    return;
  }
  // Latched commands are replayed (resubscription, broker restart): the same seq again is a no-op.
  // A lower seq is a new command (a restarted operator tool), so only equality is skipped.
  if (have_formation_ && f.seq == echoed_.formation && group_ == f.group) return;
  if (external_ && external_->group == f.group) end_external("a cmd/formation");
  const bool joins = group_ != f.group;
  apply_formation(f);
  if (joins && group_ == f.group)
    if (const auto it = group_commands_.find(f.group); it != group_commands_.end()) {
      const GroupCommands kept = it->second;  // a copy: applying may not touch the map, but be sure
      if (kept.params) apply_group_command(*kept.params, now_s);
      // A group's external task is joined by its own command only (it names its members), never by a formation.
      if (kept.task && !std::holds_alternative<bus::ExternalCmd>(*kept.task)) apply_group_command(*kept.task, now_s);
    }
}

void RobotApp::on_group_command(const std::string& group, const bus::Message& m, double now_s) {
  // Kept per group (the newest task and params of each), so a robot that joins a group later takes up the
  // group's current task (the broker latches each group's newest too, so a restarted robot hears them again).
  if (group_commands_.size() >= kMaxRememberedGroups && !group_commands_.contains(group))
    group_commands_.erase(group_commands_.begin());
  auto& kept = group_commands_[group];
  if (std::holds_alternative<bus::ParamsCmd>(m))
    kept.params = m;
  else
    kept.task = m;
  if (in_group(group)) apply_group_command(m, now_s);
}

void RobotApp::apply_group_command(const bus::Message& message, double now_s) {
  if (const auto* x = std::get_if<bus::ExternalCmd>(&message)) {
    apply_external(*x);
  } else if (const auto* g = std::get_if<bus::GoalCmd>(&message)) {
    if (have_task_ && g->seq == echoed_.goal) return;
    end_external("a cmd/goal");
    controller_.set_leader_task(control::GoalTask{{g->x_m, g->y_m}, g->speed_mps}, now_s);
    echoed_.goal = g->seq;
    have_task_ = true;
  } else if (const auto* path = std::get_if<bus::PathCmd>(&message)) {
    if (have_task_ && path->seq == echoed_.path) return;
    end_external("a cmd/path");
    have_task_ = true;
    std::vector<Vec2> wps;
    if (self_) wps.push_back(self_->pose.position());  // start from where the robot is
    for (const auto& w : path->waypoints) wps.emplace_back(w.x_m, w.y_m);
    if (wps.size() >= 2)
      controller_.set_leader_task(control::PolylineReference(std::move(wps), path->speed_mps,
                                                             path->corner_radius_m.value_or(path_corner_radius_m_)),
                                  now_s);
    echoed_.path = path->seq;
  } else if (const auto* params = std::get_if<bus::ParamsCmd>(&message)) {
    if (have_params_ && params->seq == echoed_.params) return;
    have_params_ = true;
    apply_params(*params, now_s);
  }
}

bool RobotApp::in_group(const std::string& group) const { return group_ && *group_ == group; }

void RobotApp::leave_group() {
  end_external("leaving the group");
  controller_.set_formation(control::Formation{-1, {}});
  formation_ids_.clear();
  controller_.set_leader_task(std::monostate{}, 0.0);  // another group's goal is not this robot's
  group_.reset();
  have_formation_ = false;
  have_task_ = false;
  have_params_ = false;
}

void RobotApp::apply_formation(const bus::FormationCmd& cmd) {
  std::vector<int> members = known_robots();
  const bool listed = !cmd.members.empty() || !cmd.group.empty();      // else 1.x: every robot in poses
  if (listed) members.assign(cmd.members.begin(), cmd.members.end());  // the group's, in order
  if (std::find(members.begin(), members.end(), config_.id) == members.end()) members.push_back(config_.id);
  if (!listed) std::sort(members.begin(), members.end());
  auto f = model::to_formation(cmd, members, config_.control.robot.offset_d_m);
  Result<> valid = f ? Result<>() : Result<>(f.error());
  if (f) {
    std::vector<int> known = members;
    for (const auto& s : f->followers)
      for (int l : s.leaders())
        if (std::find(known.begin(), known.end(), l) == known.end()) known.push_back(l);
    known.push_back(f->leader_id);
    for (const auto& s : f->followers) known.push_back(s.id);
    valid = control::validate(*f, known);
  }
  if (!valid) {
    const std::string& why = valid.error().message;
    set_error("formation", "cmd/formation " + std::to_string(cmd.seq) + " refused: " + why);
    log_->error("cmd/formation {} refused: {}", cmd.seq, why);
    return;
  }
  clear_error("formation");
  if (group_ != cmd.group) {
    if (group_) log_->info("group '{}' -> '{}'", *group_, cmd.group);
    leave_group();  // the old group's task and gains' echo do not carry over
    group_ = cmd.group;
  }
  controller_.set_formation(*f);
  formation_ids_ = {f->leader_id};
  for (const auto& spec : f->followers) {
    formation_ids_.push_back(spec.id);
    for (int l : spec.leaders()) formation_ids_.push_back(l);
  }
  std::sort(formation_ids_.begin(), formation_ids_.end());
  read_formation_poses();
  // A later cmd/path rounds its corners to what this formation can follow (a path under way keeps its own).
  const auto fp =
      control::formation_footprint(*f, config_.control.robot.offset_d_m, config_.control.robot.safety.body_radius_m);
  path_corner_radius_m_ = f->leader_id == config_.id ? control::formation_corner_radius_m(fp.left_m, fp.right_m) : 0.0;
  footprint_m_ = std::max(fp.left_m, fp.right_m);
  obstacles_changed_ = true;  // the leader's orbits widen with the footprint: so does the obstacles' reach
  echoed_.formation = cmd.seq;
  have_formation_ = true;
  log_->info("formation {} of group '{}' (seq {}): {}", cmd.preset.empty() ? std::string("custom") : cmd.preset,
             cmd.group, cmd.seq,
             controller_.is_leader()     ? "leader"
             : controller_.is_follower() ? "follower"
                                         : "not in it");
}

void RobotApp::apply_params(const bus::ParamsCmd& cmd, double /*now_s*/) {
  // Gains a user tunes live (jetswarm::model's table, with its bounds); the rest stays in the config
  // file. All or nothing: one refused entry refuses the command, unapplied and unechoed.
  model::ControlConfig c = config_.control;
  std::string refused;
  for (const auto& p : cmd.params) {
    if (auto why = model::refuse_live_param(p.key, p.value))
      refused += (refused.empty() ? "" : "; ") + *why;
    else
      model::find_key(p.key)->field(c) = p.value;
  }
  if (!refused.empty()) {
    set_error("params", "cmd/params " + std::to_string(cmd.seq) + " refused: " + refused);
    log_->error("cmd/params {} refused: {}", cmd.seq, refused);
    return;
  }
  clear_error("params");
  config_.control = c;
  controller_.set_gains(c.gains);  // every live key is a formation gain (tests/model checks it)
  echoed_.params = cmd.seq;
}

void RobotApp::set_error(const std::string& source, std::string message) { errors_[source] = std::move(message); }

void RobotApp::clear_error(const std::string& source) { errors_.erase(source); }

std::string RobotApp::last_error() const {
  std::string out;
  for (const auto& [source, message] : errors_) out += (out.empty() ? "" : "; ") + message;
  return out;
}

void RobotApp::record_cycle(double period_s, bool overrun) {
  period_sum_s_ += period_s;
  ++periods_;
  period_max_s_ = std::max(period_max_s_, period_s);
  if (overrun) ++overruns_;
}

void RobotApp::log_stall(const control::SafetyFilter::Output& safety) {
  // Counters only grow (a step that skips the filter reports 0): one line per stall the filter starts.
  if (safety.deadlocks <= stalls_logged_) return;
  const auto& p = config_.control.robot.safety;
  if (safety.infeasible_stalls > infeasible_stalls_logged_)
    log_->warn(
        "safety: stall {} (infeasible {}): no safe command for {:.1f} s while asked to move (robots at one "
        "pose, or squeezed): steering aside under relaxed barriers for {:.1f} s",
        safety.deadlocks, safety.infeasible_stalls, p.stall_time_s, p.recover_time_s);
  else
    log_->warn(
        "safety: stall {}: held back by the filter for {:.1f} s while asked to move: steering aside for "
        "{:.1f} s",
        safety.deadlocks, p.stall_time_s, p.recover_time_s);
  stalls_logged_ = safety.deadlocks;
  infeasible_stalls_logged_ = std::max(infeasible_stalls_logged_, safety.infeasible_stalls);
}

void RobotApp::log_leader_stall(const control::RobotOutput& out, double now_s) {
  // One line per stall, at most one every kLeaderStallLogEvery_s: a stall that ends and comes back (a leader
  // held by its neighbours) would otherwise log every stall_after_s; the next line counts what it skipped.
  constexpr double kLeaderStallLogEvery_s = 30.0;
  const int stalls = controller_.leader_stalls();
  if (stalls <= leader_stalls_logged_) return;
  if (leader_stall_logged_s_ && now_s - *leader_stall_logged_s_ < kLeaderStallLogEvery_s) return;
  log_->warn(
      "leader: stall {} ({} since the last line): its law drives it ({}) but the camera shows no progress for "
      "{:.1f} s: turning at a rate its drive performs until it moves",
      stalls, stalls - leader_stalls_logged_, control::to_string(out.mode), config_.control.robot.stall.after_s);
  leader_stalls_logged_ = stalls;
  leader_stall_logged_s_ = now_s;
}

RobotApp::Step RobotApp::step(double now_s) {
  if (obstacle_cull_due()) cull_obstacles();
  control::RobotInput in;
  in.time_s = now_s;
  in.self = self_;
  in.neighbours = neighbours_.values();  // in id order, as they lie
  in.obstacles = obstacles_;
  in.estop = estop();
  in.external = velocity_;

  Step out;
  out.output = controller_.step(in);
  bus::RobotState& s = out.state;
  s.id = static_cast<std::uint16_t>(config_.id);
  s.stamp_s = now_s;
  s.mode = to_bus(out.output.mode);
  s.pose = out.output.estimate;
  s.v_mps = out.output.wheels.applied.v_mps;
  s.w_radps = out.output.wheels.applied.w_radps;
  s.left_mps = out.output.wheels.left_mps;
  s.right_mps = out.output.wheels.right_mps;
  s.pose_age_s = self_ ? std::clamp(now_s - self_->capture_time_s, 0.0, 1e9) : 1e9;
  s.battery_v = battery_v_;
  s.last_error = last_error();
  s.firmware_version = config_.firmware_version;
  s.loop_period_mean_s = periods_ > 0 ? period_sum_s_ / static_cast<double>(periods_) : 0.0;
  s.loop_period_max_s = period_max_s_;
  s.loop_overruns = overruns_;
  s.echoed = echoed_;
  s.estop_engages = estop_latch_.active();
  s.group = group_;
  s.deadlock_recoveries = static_cast<std::uint32_t>(out.output.safety.deadlocks);
  log_stall(out.output.safety);
  s.stalled = out.output.stalled;
  s.leader_stalls = static_cast<std::uint32_t>(controller_.leader_stalls());
  log_leader_stall(out.output, now_s);
  s.velocity_seq = external_ ? velocity_seq_ : 0;
  if (external_ && velocity_) s.command_age_s = std::max(now_s - velocity_->received_s, 0.0);

  // What the others act on at once (a mode, a command confirmed, an error, the group) goes out at once. The
  // applied twist changes at nearly every step under camera noise: alone, it goes out at most at
  // state_max_rate_hz (as swarm-sim models the states): every state is a wake-up of each robot that uses it
  // (docs/PERFORMANCE.md, 100 robots).
  const bool changed = !last_state_ || last_state_->mode != s.mode || last_state_->last_error != s.last_error ||
                       last_state_->stalled != s.stalled || last_state_->echoed.formation != s.echoed.formation ||
                       last_state_->echoed.goal != s.echoed.goal || last_state_->echoed.estop != s.echoed.estop ||
                       last_state_->echoed.external != s.echoed.external || last_state_->group != s.group ||
                       last_state_->estop_engages != s.estop_engages;
  const bool twist_changed = last_state_ && (std::abs(last_state_->v_mps - s.v_mps) > 1e-4 ||
                                             std::abs(last_state_->w_radps - s.w_radps) > 1e-4);
  // 1 ms of slack: a 50 Hz loop's ticks never quite add up to the period in floating point.
  const auto since = [&](double rate_hz) {
    return !last_publish_s_ || now_s - *last_publish_s_ >= 1.0 / rate_hz - 1e-3;
  };
  const bool due =
      since(config_.control.state_min_rate_hz) || (twist_changed && since(config_.control.state_max_rate_hz));
  out.publish_state = changed || due;
  if (out.publish_state) {
    last_publish_s_ = now_s;
    last_state_ = s;
  }
  return out;
}

}  // namespace jetswarm::fw

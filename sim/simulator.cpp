#include "jetswarm/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <queue>
#include <set>

#include "jetswarm/drivers/wheel_drive.hpp"
#include "jetswarm/sim/floor.hpp"
#include "jetswarm/sim/stuck.hpp"

namespace jetswarm::sim {

namespace {

using control::NeighbourInput;
using control::PoseStamped;
using control::RobotController;
using control::RobotInput;

struct StateMsg {
  std::size_t robot;  // index in Scenario::robots
  double deliver_s;
  double stamp_s;
  Twist applied;
};

// Fixed-rate schedule with a phase, robust to rates that do not divide the physics rate.
struct Ticker {
  double period_s;
  double next_s;
  bool due(double t_s) {
    if (t_s + 1e-9 < next_s) return false;
    next_s += period_s;
    return true;
  }
};

// One fixed-rate Ticker per robot, kept in a heap by next tick: a physics step looks only at the robots
// due then, not at all of them (100 robots, 1 kHz: the scan alone was 5 % of the run).
class TickQueue {
 public:
  explicit TickQueue(std::vector<Ticker> tickers) : tick_(std::move(tickers)) {
    for (std::size_t i = 0; i < tick_.size(); ++i) heap_.push({tick_[i].next_s, i});
  }
  /// The robots whose Ticker is due at t (each once, in index order, as a scan over all would find
  /// them), their next ticks scheduled.
  const std::vector<std::size_t>& due(double t_s) {
    due_.clear();
    while (!heap_.empty() && !(t_s + 1e-9 < heap_.top().first)) {
      due_.push_back(heap_.top().second);
      heap_.pop();
    }
    std::sort(due_.begin(), due_.end());
    for (const std::size_t i : due_) {
      tick_[i].due(t_s);
      heap_.push({tick_[i].next_s, i});
    }
    return due_;
  }

 private:
  using Entry = std::pair<double, std::size_t>;
  std::vector<Ticker> tick_;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap_;
  std::vector<std::size_t> due_;
};

Sample::Follower follower_sample(const control::FollowerSpec& spec, std::size_t group, const Scenario& sc,
                                 const std::vector<Pose2>& truth, const std::vector<std::size_t>& index_of) {
  Sample::Follower f;
  f.id = spec.id;
  f.group = group;
  f.leaders = spec.leaders();
  const double d = sc.control.robot.offset_d_m;
  const Pose2& self = truth[index_of[static_cast<std::size_t>(spec.id)]];
  std::vector<Pose2> leaders;
  for (int l : spec.leaders()) leaders.push_back(truth[index_of[static_cast<std::size_t>(l)]]);
  f.target = control::target_point(spec, leaders);
  f.error_m = (self.offset_point(d) - f.target).norm();
  for (const auto& lp : leaders) f.l_m.push_back((self.offset_point(d) - lp.position()).norm());
  if (const auto* lp = std::get_if<control::LPsiSpec>(&spec.law)) {
    f.l_set_m = {lp->l_m};
    const auto m = control::measure_lpsi(leaders[0], self, d);
    f.psi_rad = lp->frame == control::BearingFrame::World ? wrap_angle(m.psi_rad + leaders[0].heading_rad) : m.psi_rad;
    f.psi_set_rad = lp->psi_rad;
  } else {
    const auto& ll = std::get<control::LLSpec>(spec.law);
    f.l_set_m = {ll.l_ik_m, ll.l_jk_m};
  }
  return f;
}

}  // namespace

Sample::Follower measure_follower(const control::FollowerSpec& spec, std::size_t group, const Scenario& sc,
                                  const std::vector<Pose2>& truth) {
  int max_id = 0;
  for (const auto& r : sc.robots) max_id = std::max(max_id, r.id);
  std::vector<std::size_t> index_of(static_cast<std::size_t>(max_id) + 1, 0);
  for (std::size_t i = 0; i < sc.robots.size(); ++i) index_of[static_cast<std::size_t>(sc.robots[i].id)] = i;
  return follower_sample(spec, group, sc, truth, index_of);
}

Simulator::Simulator(const Scenario& scenario) : sc_(scenario) {}

Result Simulator::run(const RunOptions& options) {
  const Scenario& sc = sc_;
  const std::size_t n = sc.robots.size();
  int max_id = 0;
  for (const auto& r : sc.robots) max_id = std::max(max_id, r.id);
  std::vector<std::size_t> index_of(static_cast<std::size_t>(max_id) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) index_of[static_cast<std::size_t>(sc.robots[i].id)] = i;

  // The floor and the camera: the same World that `swarm-sim world` runs behind the bus.
  World world(sc, 0.0);
  // Every robot is uncalibrated on the sim board, as the robot configs `swarm-sim world` writes; its control
  // knows the drive's exact-zero stop, as swarm-fw's does (firmware/app/run.cpp).
  const drivers::WheelCalibration uncalibrated{};
  control::RobotParams robot_params = sc.control.robot;
  robot_params.wheel_stop_below_mps = uncalibrated.stop_below_mps;
  std::vector<RobotController> controllers;
  for (const auto& r : sc.robots) {
    controllers.emplace_back(r.id, robot_params, sc.control.leader, sc.control.gains);
    controllers.back().set_formation(control::Formation{-1, {}});  // not in a group: idle
  }
  // Each group's current formation (a formation of the leader alone when none is given).
  std::vector<control::Formation> formations;
  auto apply_formation = [&](std::size_t g, const control::Formation& f) {
    for (int id : sc.groups[g].members()) controllers[index_of[static_cast<std::size_t>(id)]].set_formation(f);
    for (const auto& fs : f.followers) controllers[index_of[static_cast<std::size_t>(fs.id)]].set_formation(f);
    formations[g] = f;
  };
  std::vector<std::size_t> leader_of_group;
  for (std::size_t g = 0; g < sc.groups.size(); ++g) {
    const Group& grp = sc.groups[g];
    formations.push_back(control::Formation{grp.leader_id, {}});
    apply_formation(g, grp.formation ? *grp.formation : control::Formation{grp.leader_id, {}});
    leader_of_group.push_back(index_of[static_cast<std::size_t>(grp.leader_id)]);
    controllers[leader_of_group.back()].set_leader_task(grp.task, 0.0);
  }
  std::vector<control::LeaderTask> tasks;
  for (const auto& grp : sc.groups) tasks.push_back(grp.task);
  std::size_t next_event = 0;

  const double dt = 1.0 / sc.timing.physics_rate_hz;
  const double control_period = 1.0 / sc.control.rate_hz;
  Ticker record{control_period, 0.0};
  std::vector<Ticker> control_ticks;
  std::vector<Ticker> state_ticks;
  for (std::size_t i = 0; i < n; ++i) {
    // Robots are not synchronised: spread their control phases over one period.
    const double phase = control_period * static_cast<double>(i) / static_cast<double>(n);
    control_ticks.push_back({control_period, phase});
    state_ticks.push_back({1.0 / sc.timing.state_rate_hz, phase});
  }
  TickQueue control_tick(std::move(control_ticks));
  TickQueue state_tick(std::move(state_ticks));

  // Every robot's state messages on the bus, in delivery order (one delay for all: publish order).
  std::deque<StateMsg> states_in_flight;
  std::vector<NeighbourInput> neighbours(n);
  for (std::size_t i = 0; i < n; ++i) neighbours[i].id = sc.robots[i].id;
  std::vector<control::RobotOutput> outputs(n);
  std::vector<control::WheelCommand> wheels(n);

  Result result;
  const std::size_t leader_index = leader_of_group[0];
  std::vector<std::optional<double>> goal_time(sc.groups.size());
  int deadlocks = 0;
  int infeasible_stalls = 0;
  // Each robot's counts so far (a stopped step reports none, so the largest seen is the count).
  std::vector<int> deadlocks_of(n, 0);
  std::vector<int> infeasible_of(n, 0);
  int leader_stalls = 0;
  std::vector<int> stalls_of(n, 0);
  const auto steps = static_cast<long long>(std::ceil(sc.duration_s / dt));
  for (long long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * dt;

    // Operator events: a group's new formation or task.
    while (next_event < sc.events.size() && sc.events[next_event].at_s <= t + 1e-12) {
      const Event& ev = sc.events[next_event++];
      if (ev.assign_nearest) {
        // The operator gives the preset's slots out by where the robots are now (truth: what it sees).
        const std::vector<Pose2>& now = world.truth();
        std::map<int, Vec2> at;
        for (int id : ev.assign_nearest->ids) at[id] = now[index_of[static_cast<std::size_t>(id)]].position();
        const Pose2& lp = now[index_of[static_cast<std::size_t>(ev.assign_nearest->ids.front())]];
        const double d = sc.control.robot.offset_d_m;
        auto ids = control::assign_preset_slots(ev.formation_name, ev.assign_nearest->ids, ev.assign_nearest->spacing_m,
                                                d, lp, at);
        auto f =
            ids ? control::formation_preset(ev.formation_name, *ids, ev.assign_nearest->spacing_m, d) : ids.error();
        apply_formation(ev.group, f ? *f : *ev.formation);  // the scenario loader checked the preset applies
      } else if (ev.formation) {
        apply_formation(ev.group, *ev.formation);
      }
      if (ev.task) {
        tasks[ev.group] = *ev.task;
        goal_time[ev.group].reset();
        controllers[leader_of_group[ev.group]].set_leader_task(*ev.task, t);
      }
    }

    // Camera: the world's frames due now (one message for all robots, in Scenario::robots order).
    for (const auto& f : world.frames_due(t)) {
      for (std::size_t i = 0; i < n; ++i) {
        const auto& m = f.measured.robots[i];
        neighbours[i].pose = PoseStamped{{m.x_m, m.y_m, m.heading_rad}, f.measured.capture_time_s};
      }
    }
    while (!states_in_flight.empty() && states_in_flight.front().deliver_s <= t + 1e-12) {
      const StateMsg& m = states_in_flight.front();
      neighbours[m.robot].applied = m.applied;
      neighbours[m.robot].state_time_s = m.stamp_s;
      states_in_flight.pop_front();
    }

    // Control: each robot runs the firmware's step on what it has received.
    for (const std::size_t i : control_tick.due(t)) {
      RobotInput in;
      in.time_s = t;
      in.self = neighbours[i].pose;
      in.neighbours = neighbours;
      in.obstacles = sc.obstacles;
      outputs[i] = controllers[i].step(in);
      wheels[i] = outputs[i].wheels;
      // What a robot on the sim board sends: the world's motor model turns the duties into wheel speeds.
      const auto sent = drivers::sim_board_wheels(wheels[i].left_mps, wheels[i].right_mps,
                                                  sc.control.robot.max_wheel_speed_mps, uncalibrated, uncalibrated);
      world.set_wheel_duties(sc.robots[i].id, sent.left_duty, sent.right_duty, t);
      if (outputs[i].safety.deadlocks > deadlocks_of[i]) {
        deadlocks += outputs[i].safety.deadlocks - deadlocks_of[i];
        deadlocks_of[i] = outputs[i].safety.deadlocks;
      }
      if (outputs[i].safety.infeasible_stalls > infeasible_of[i]) {
        infeasible_stalls += outputs[i].safety.infeasible_stalls - infeasible_of[i];
        infeasible_of[i] = outputs[i].safety.infeasible_stalls;
      }
      if (outputs[i].stalls > stalls_of[i]) {
        leader_stalls += outputs[i].stalls - stalls_of[i];
        stalls_of[i] = outputs[i].stalls;
      }
      for (std::size_t g = 0; g < leader_of_group.size(); ++g)
        if (leader_of_group[g] == i && !goal_time[g] && outputs[i].mode == control::Mode::GoalReached) goal_time[g] = t;
    }
    for (const std::size_t i : state_tick.due(t))
      states_in_flight.push_back({i, t + sc.timing.bus_delay_s, t, outputs[i].wheels.applied});

    if (options.record && record.due(t)) {
      Sample s;
      s.t_s = t;
      const std::vector<Pose2>& truth = world.truth();  // every robot's arc up to t
      s.robots.reserve(n);
      for (std::size_t i = 0; i < n; ++i)
        s.robots.push_back(
            {truth[i], outputs[i].wheels.applied, wheels[i].left_mps, wheels[i].right_mps, outputs[i].mode});
      for (std::size_t li : leader_of_group) s.leader_speed_mps.push_back(std::abs(world.twist(li).v_mps));
      s.deadlocks = deadlocks;
      s.infeasible_stalls = infeasible_stalls;
      s.leader_stalls = leader_stalls;
      if (const auto& ref = outputs[leader_index].leader.reference) {
        s.reference = ref;
        s.tracking = control::tracking_error(truth[leader_index], ref->pose);
      }
      for (std::size_t g = 0; g < formations.size(); ++g)
        for (const auto& spec : formations[g].followers)
          s.followers.push_back(follower_sample(spec, g, sc, truth, index_of));
      result.samples.push_back(std::move(s));
    }

    // World: the wheels perform the duties through each robot's motor model; exact arcs, integrated
    // when a robot's command changes or the poses are read (a capture, a sample), not every step.
    world.advance_to(t + dt);

    // Stop once every group that has a goal reached it (and nothing more is scheduled).
    bool all_done = next_event >= sc.events.size();
    std::optional<double> last_goal;
    for (std::size_t g = 0; g < tasks.size(); ++g) {
      if (!std::holds_alternative<control::GoalTask>(tasks[g])) continue;
      all_done = all_done && goal_time[g].has_value();
      if (goal_time[g]) last_goal = std::max(last_goal.value_or(0.0), *goal_time[g]);
    }
    if (all_done && last_goal && t >= *last_goal + sc.scoring.linger_after_goal_s) break;
    if (options.progress && k % 10000 == 0 && !options.progress(t)) break;
  }
  if (options.record) result.metrics = compute_metrics(sc, result.samples);
  return result;
}

Metrics compute_metrics(const Scenario& sc, const std::vector<Sample>& samples) {
  Metrics m;
  if (samples.empty()) return m;
  const std::size_t n = sc.robots.size();
  auto index_of = [&](int id) {
    for (std::size_t i = 0; i < n; ++i)
      if (sc.robots[i].id == id) return i;
    return std::size_t{0};
  };
  m.simulated_s = samples.back().t_s;
  m.deadlock_recoveries = samples.back().deadlocks;
  m.infeasible_stall_recoveries = samples.back().infeasible_stalls;
  m.leader_stalls = samples.back().leader_stalls;
  m.stuck_robots = stuck_followers(samples);

  // Goals: every group's final task (after events) must be reached, from when that task was set: an
  // event that changes only a formation, or another group's task, does not move a group's goal time.
  std::vector<control::LeaderTask> tasks;
  for (const auto& g : sc.groups) tasks.push_back(g.task);
  std::vector<double> task_set_s(sc.groups.size(), 0.0);
  for (const auto& ev : sc.events) {  // sorted by at_s: the last one wins
    if (!ev.task) continue;
    tasks[ev.group] = *ev.task;
    task_set_s[ev.group] = ev.at_s;
  }
  bool all_reached = true;
  bool any_goal = false;
  m.groups.resize(sc.groups.size());
  for (std::size_t g = 0; g < sc.groups.size(); ++g) {
    const std::size_t li = index_of(sc.groups[g].leader_id);
    Metrics::PerGroup& pg = m.groups[g];
    pg.leader_id = sc.groups[g].leader_id;
    std::optional<Vec2> end;
    if (const auto* goal = std::get_if<control::GoalTask>(&tasks[g])) end = goal->goal;
    if (const auto* poly = std::get_if<control::PolylineReference>(&tasks[g])) end = poly->waypoints().back();
    if (!end) continue;
    any_goal = true;
    const double err = (samples.back().robots[li].truth.position() - *end).norm();
    m.final_goal_error_m = std::max(m.final_goal_error_m.value_or(0.0), err);
    std::optional<double> reached_at;
    if (std::holds_alternative<control::GoalTask>(tasks[g])) {
      for (const auto& s : samples) {
        if (s.t_s >= task_set_s[g] && s.robots[li].mode == control::Mode::GoalReached) {
          reached_at = s.t_s;
          break;
        }
      }
    } else if (err < 0.02) {
      reached_at = std::get<control::PolylineReference>(tasks[g]).duration_s();
    } else {
      // Late (slowed at a corner, or a detour): the leader drove to the path's end as to a goal and stopped
      // there inside its tolerance as its camera sees it.
      for (const auto& s : samples) {
        if (s.t_s >= task_set_s[g] && s.robots[li].mode == control::Mode::GoalReached) {
          reached_at = s.t_s;
          break;
        }
      }
    }
    all_reached = all_reached && reached_at.has_value();
    pg.goal_reached = reached_at.has_value();
    pg.time_to_goal_s = reached_at;
    pg.final_goal_error_m = err;
    if (reached_at) m.time_to_goal_s = std::max(m.time_to_goal_s.value_or(0.0), *reached_at);
    for (const auto& s : samples)
      m.leader_unreachable = m.leader_unreachable || s.robots[li].mode == control::Mode::Unreachable;
  }
  m.goal_reached = any_goal && all_reached;
  if (!m.goal_reached) m.time_to_goal_s.reset();

  // Tracking (group 0's line and polyline references), after the scoring start.
  double sum2 = 0.0;
  double worst = 0.0;
  double worst_heading = 0.0;
  std::size_t count = 0;
  for (const auto& s : samples) {
    if (!s.tracking || s.t_s < sc.scoring.start_s) continue;
    const double e2 = s.tracking->along_m * s.tracking->along_m + s.tracking->lateral_m * s.tracking->lateral_m;
    sum2 += e2;
    worst = std::max(worst, std::sqrt(e2));
    worst_heading = std::max(worst_heading, std::abs(s.tracking->heading_rad));
    ++count;
  }
  if (count > 0) {
    m.tracking_rms_error_m = std::sqrt(sum2 / static_cast<double>(count));
    m.tracking_max_error_m = worst;
    m.tracking_max_heading_error_rad = worst_heading;
  }

  // Formation: pooled over every follower of every group; per follower by id.
  std::optional<double> last_above;
  bool any_follower = false;
  double all2 = 0.0;
  double all_max = 0.0;
  std::size_t all_n = 0;
  double mov2 = 0.0;
  std::size_t mov_n = 0;
  std::map<int, std::pair<double, std::size_t>> per2;
  std::map<int, double> permax;
  std::vector<std::pair<double, std::size_t>> by_depth2;  // [depth - 1]: sum of squares, count
  std::vector<std::pair<double, std::size_t>> by_reach2;  // [reach bin]: sum of squares, count
  std::vector<std::set<int>> reach_ids;                   // [reach bin]: the followers sampled there
  std::vector<std::pair<double, std::size_t>> group2(sc.groups.size(), {0.0, 0});
  std::vector<double> group_max(sc.groups.size(), 0.0);
  for (const auto& s : samples) {
    std::map<int, std::size_t> depth_of;  // this instant's formation: leaders come before their followers
    for (const auto& f : s.followers) {
      any_follower = true;
      std::size_t depth = 1;
      for (int l : f.leaders)
        if (const auto it = depth_of.find(l); it != depth_of.end()) depth = std::max(depth, it->second + 1);
      depth_of[f.id] = depth;
      const double e = f.error_m;
      if (e >= sc.scoring.settle_threshold_m) last_above = s.t_s;
      if (s.t_s < sc.scoring.start_s) continue;
      if (by_depth2.size() < depth) by_depth2.resize(depth, {0.0, 0});
      by_depth2[depth - 1].first += e * e;
      ++by_depth2[depth - 1].second;
      const Vec2 leader_at = s.robots[index_of(sc.groups[f.group].leader_id)].truth.position();
      const auto bin = static_cast<std::size_t>((f.target - leader_at).norm() / Metrics::kReachBinM);
      if (by_reach2.size() <= bin) {
        by_reach2.resize(bin + 1, {0.0, 0});
        reach_ids.resize(bin + 1);
      }
      by_reach2[bin].first += e * e;
      ++by_reach2[bin].second;
      reach_ids[bin].insert(f.id);
      group2[f.group].first += e * e;
      ++group2[f.group].second;
      group_max[f.group] = std::max(group_max[f.group], e);
      all2 += e * e;
      all_max = std::max(all_max, e);
      ++all_n;
      per2[f.id].first += e * e;
      ++per2[f.id].second;
      permax[f.id] = std::max(permax[f.id], e);
      if (s.leader_speed_mps[f.group] > sc.scoring.moving_above_mps) {
        mov2 += e * e;
        ++mov_n;
      }
    }
  }
  if (any_follower) {
    if (!last_above) {
      m.formation_settle_time_s = 0.0;
    } else if (*last_above < samples.back().t_s && samples.size() > 1) {
      m.formation_settle_time_s = *last_above + (samples[1].t_s - samples[0].t_s);
    }
  }
  if (all_n > 0) {
    m.formation_rms_error_m = std::sqrt(all2 / static_cast<double>(all_n));
    m.formation_max_error_m = all_max;
    for (const auto& [id, acc] : per2)
      m.followers.push_back({id, std::sqrt(acc.first / static_cast<double>(acc.second)), permax[id]});
    for (std::size_t g = 0; g < m.groups.size(); ++g) {
      if (group2[g].second == 0) continue;
      m.groups[g].formation_rms_error_m = std::sqrt(group2[g].first / static_cast<double>(group2[g].second));
      m.groups[g].formation_max_error_m = group_max[g];
    }
    for (const auto& [depth_sum2, depth_n] : by_depth2)
      m.formation_rms_by_depth_m.push_back(depth_n > 0 ? std::sqrt(depth_sum2 / static_cast<double>(depth_n)) : 0.0);
    for (std::size_t b = 0; b < by_reach2.size(); ++b)
      if (by_reach2[b].second > 0)
        m.formation_rms_by_reach_m.push_back({static_cast<double>(b) * Metrics::kReachBinM,
                                              std::sqrt(by_reach2[b].first / static_cast<double>(by_reach2[b].second)),
                                              reach_ids[b].size()});
  }
  if (mov_n > 0) m.formation_rms_moving_error_m = std::sqrt(mov2 / static_cast<double>(mov_n));

  // Clearances and collisions (bodies by body_radius_m), counted as entries into contact.
  std::vector<char> is_leader(n, 0);
  for (const auto& g : sc.groups) is_leader[index_of(g.leader_id)] = 1;
  m.min_obstacle_clearance_m = std::numeric_limits<double>::infinity();
  m.min_leader_obstacle_clearance_m = std::numeric_limits<double>::infinity();
  m.min_robot_separation_m = std::numeric_limits<double>::infinity();
  const double body = sc.body_radius_m;
  std::vector<char> touching_obstacle(n * sc.obstacles.size(), 0);
  std::vector<char> touching_robot(n * n, 0);
  for (const auto& s : samples) {
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2 p = s.robots[i].truth.position();
      for (std::size_t o = 0; o < sc.obstacles.size(); ++o) {
        const double gap = (p - sc.obstacles[o].center).norm() - sc.obstacles[o].radius_m - body;
        m.min_obstacle_clearance_m = std::min(m.min_obstacle_clearance_m, gap);
        if (is_leader[i] != 0) m.min_leader_obstacle_clearance_m = std::min(m.min_leader_obstacle_clearance_m, gap);
        char& was = touching_obstacle[i * sc.obstacles.size() + o];
        if (gap < 0.0 && was == 0) ++m.robot_obstacle_collisions;
        was = gap < 0.0 ? 1 : 0;
      }
      for (std::size_t j = i + 1; j < n; ++j) {
        const double dist = (p - s.robots[j].truth.position()).norm();
        m.min_robot_separation_m = std::min(m.min_robot_separation_m, dist);
        char& was = touching_robot[i * n + j];
        if (dist < 2.0 * body && was == 0) ++m.robot_robot_collisions;
        was = dist < 2.0 * body ? 1 : 0;
      }
    }
  }
  m.collisions = m.robot_obstacle_collisions + m.robot_robot_collisions;

  // Stalls: a robot that should move and does not (slower than kStalledBelowMps over a sample): a leader
  // while its law drives (tracking, to the goal, avoiding), a follower while its group's leader moves.
  constexpr double kStalledBelowMps = 0.005;
  std::vector<std::size_t> group_of(n, sc.groups.size());
  for (std::size_t g = 0; g < sc.groups.size(); ++g)
    for (int id : sc.groups[g].members()) group_of[index_of(id)] = g;
  std::vector<std::optional<double>> stalled_since(n);
  for (std::size_t k = 1; k < samples.size(); ++k) {
    const Sample& s = samples[k];
    const double dt = s.t_s - samples[k - 1].t_s;
    if (!(dt > 0.0)) continue;
    for (std::size_t i = 0; i < n; ++i) {
      const auto mode = s.robots[i].mode;
      const bool drives =
          mode == control::Mode::Tracking || mode == control::Mode::GoingToGoal || mode == control::Mode::Avoiding;
      const bool follows = mode == control::Mode::Formation || mode == control::Mode::FormationFallback;
      const std::size_t g = group_of[i];
      const bool should_move =
          drives || (follows && g < s.leader_speed_mps.size() && s.leader_speed_mps[g] > sc.scoring.moving_above_mps);
      const double speed = (s.robots[i].truth.position() - samples[k - 1].robots[i].truth.position()).norm() / dt;
      if (!should_move || speed >= kStalledBelowMps) {
        stalled_since[i].reset();
        continue;
      }
      if (!stalled_since[i]) stalled_since[i] = samples[k - 1].t_s;
      const double length = s.t_s - *stalled_since[i];
      if (length > m.longest_stall_s) {
        m.longest_stall_s = length;
        m.longest_stall_robot = sc.robots[i].id;
      }
    }
  }
  return m;
}

}  // namespace jetswarm::sim

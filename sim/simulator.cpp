#include "jetswarm/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>

#include "jetswarm/model/formation_command.hpp"
#include "jetswarm/sim/floor.hpp"
#include "jetswarm/sim/robot_host.hpp"
#include "jetswarm/sim/scenario_commands.hpp"

namespace jetswarm::sim {

namespace {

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

namespace {

// One run of a scenario: the World (floor and camera, as `swarm-sim world` runs it) and the robots, each
// swarm-fw's own robot host (RobotHost), at the physics rate in simulated time.
class Run {
 public:
  Run(const Scenario& sc, const RunOptions& options)
      : sc_(sc),
        options_(options),
        world_(sc, 0.0),
        robots_(sc, RobotHost::sim_board_control(sc)),
        record_{period(sc), 0.0} {
    const std::size_t n = sc.robots.size();
    int max_id = 0;
    for (const auto& r : sc.robots) max_id = std::max(max_id, r.id);
    index_of_.assign(static_cast<std::size_t>(max_id) + 1, 0);
    for (std::size_t i = 0; i < n; ++i) index_of_[static_cast<std::size_t>(sc.robots[i].id)] = i;
    for (const auto& g : sc.groups) {
      leader_of_group_.push_back(index_of_[static_cast<std::size_t>(g.leader_id)]);
      tasks_.push_back(g.task);
      formations_.push_back(g.formation ? *g.formation : control::Formation{g.leader_id, {}});
    }
    goal_time_.resize(sc.groups.size());
    wheels_.resize(n);
    deadlocks_of_.assign(n, 0);
    infeasible_of_.assign(n, 0);
    stalls_of_.assign(n, 0);
  }

  Result run();

 private:
  static double period(const Scenario& sc) { return 1.0 / sc.control.rate_hz; }
  void start();
  void operator_events(double t);
  void send(bus::Message m, double t);
  void send_task(std::size_t g, const control::LeaderTask& task, double t);
  void control_step(double t);
  void count(std::size_t i, const control::RobotOutput& out, double t);
  void record(double t);
  bool done(double t) const;

  const Scenario& sc_;
  const RunOptions& options_;
  World world_;
  RobotHost robots_;
  Ticker record_;
  std::vector<std::size_t> index_of_;
  std::vector<std::size_t> leader_of_group_;
  std::vector<control::LeaderTask> tasks_;
  std::vector<control::Formation> formations_;  // each group's current one (of the leader alone when none)
  std::vector<control::WheelCommand> wheels_;
  std::vector<std::optional<double>> goal_time_;
  std::size_t next_event_ = 0;
  std::uint64_t seq_ = 0;  // the operator's command count
  // The counts so far, all robots, and each robot's (a stopped step reports none: the largest seen counts).
  int deadlocks_ = 0;
  int infeasible_stalls_ = 0;
  int leader_stalls_ = 0;
  std::vector<int> deadlocks_of_;
  std::vector<int> infeasible_of_;
  std::vector<int> stalls_of_;
  Result result_;
};

// The operator's commands, through the codec, each with the next seq (robots drop a repeated one).
void Run::send(bus::Message m, double t) {
  if (auto* seq = bus::command_seq(m)) *seq = ++seq_;
  (void)robots_.deliver_to_all(m, t);
}

void Run::send_task(std::size_t g, const control::LeaderTask& task, double t) {
  // A line has no command: a path along it that outlasts the run is the same reference.
  const double line_length = 2.0 * sc_.duration_s * std::max(sc_.control.robot.max_wheel_speed_mps, 0.0) + 1.0;
  if (auto cmd = task_command(task, sc_.groups[g].name, line_length)) send(std::move(*cmd), t);
  tasks_[g] = task;
  goal_time_[g].reset();
}

// At t = 0, as an operator starts a lab's run: the obstacles (latched by the broker), each group's
// formation and task, then the resume naming every robot's start engage (it saw every robot's state).
void Run::start() {
  (void)robots_.deliver_to_all(world_.obstacles(0.0), 0.0);
  for (std::size_t g = 0; g < sc_.groups.size(); ++g) {
    send(formation_command(sc_.groups[g]), 0.0);
    send_task(g, sc_.groups[g].task, 0.0);
  }
  send(robots_.resume_all(), 0.0);
}

void Run::operator_events(double t) {
  while (next_event_ < sc_.events.size() && sc_.events[next_event_].at_s <= t + 1e-12) {
    const Event& ev = sc_.events[next_event_++];
    std::optional<control::Formation> f = ev.formation;
    if (ev.assign_nearest) {
      // The operator gives the preset's slots out by where the robots are now (truth: what it sees).
      const std::vector<Pose2>& now = world_.truth();
      std::map<int, Vec2> at;
      for (int id : ev.assign_nearest->ids) at[id] = now[index_of_[static_cast<std::size_t>(id)]].position();
      const Pose2& lp = now[index_of_[static_cast<std::size_t>(ev.assign_nearest->ids.front())]];
      const double d = sc_.control.robot.offset_d_m;
      const auto ids = control::assign_preset_slots(ev.formation_name, ev.assign_nearest->ids,
                                                    ev.assign_nearest->spacing_m, d, lp, at);
      const auto preset =
          ids ? control::formation_preset(ev.formation_name, *ids, ev.assign_nearest->spacing_m, d) : ids.error();
      if (preset) f = *preset;  // the scenario loader checked the preset applies
    }
    if (f) {
      auto cmd = model::to_command(*f);
      cmd.group = sc_.groups[ev.group].name;
      send(std::move(cmd), t);
      formations_[ev.group] = *f;
    }
    if (ev.task) send_task(ev.group, *ev.task, t);
  }
}

void Run::count(std::size_t i, const control::RobotOutput& out, double t) {
  if (out.safety.deadlocks > deadlocks_of_[i]) {
    deadlocks_ += out.safety.deadlocks - deadlocks_of_[i];
    deadlocks_of_[i] = out.safety.deadlocks;
  }
  if (out.safety.infeasible_stalls > infeasible_of_[i]) {
    infeasible_stalls_ += out.safety.infeasible_stalls - infeasible_of_[i];
    infeasible_of_[i] = out.safety.infeasible_stalls;
  }
  if (out.stalls > stalls_of_[i]) {
    leader_stalls_ += out.stalls - stalls_of_[i];
    stalls_of_[i] = out.stalls;
  }
  for (std::size_t g = 0; g < leader_of_group_.size(); ++g)
    if (leader_of_group_[g] == i && !goal_time_[g] && out.mode == control::Mode::GoalReached) goal_time_[g] = t;
}

// The robots whose loop steps now; what each sends the sim board, the world's motor model turns into
// wheel speeds.
void Run::control_step(double t) {
  for (const std::size_t i : robots_.step(t)) {
    const control::RobotOutput& out = robots_.last(i).output;
    wheels_[i] = out.wheels;
    const auto sent = robots_.board_duties(i, sc_.control.robot.max_wheel_speed_mps);
    world_.set_wheel_duties(sc_.robots[i].id, sent.left, sent.right, t);
    count(i, out, t);
  }
}

void Run::record(double t) {
  const std::size_t n = sc_.robots.size();
  Sample s;
  s.t_s = t;
  const std::vector<Pose2>& truth = world_.truth();  // every robot's arc up to t
  s.robots.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& out = robots_.last(i).output;
    s.robots.push_back({truth[i], out.wheels.applied, wheels_[i].left_mps, wheels_[i].right_mps, out.mode});
  }
  for (std::size_t li : leader_of_group_) s.leader_speed_mps.push_back(std::abs(world_.twist(li).v_mps));
  s.deadlocks = deadlocks_;
  s.infeasible_stalls = infeasible_stalls_;
  s.leader_stalls = leader_stalls_;
  const std::size_t leader = leader_of_group_[0];
  // The reference now, not at the leader's last step (it steps on each pose, between the samples).
  if (robots_.last(leader).output.leader.reference) {
    if (const auto ref = robots_.app(leader).controller().leader_reference_at(t)) {
      s.reference = ref;
      s.tracking = control::tracking_error(truth[leader], ref->pose);
    }
  }
  for (std::size_t g = 0; g < formations_.size(); ++g)
    for (const auto& spec : formations_[g].followers)
      s.followers.push_back(follower_sample(spec, g, sc_, truth, index_of_));
  result_.samples.push_back(std::move(s));
}

// Once every group that has a goal reached it (and nothing more is scheduled), and lingered.
bool Run::done(double t) const {
  bool all_done = next_event_ >= sc_.events.size();
  std::optional<double> last_goal;
  for (std::size_t g = 0; g < tasks_.size(); ++g) {
    if (!std::holds_alternative<control::GoalTask>(tasks_[g])) continue;
    all_done = all_done && goal_time_[g].has_value();
    if (goal_time_[g]) last_goal = std::max(last_goal.value_or(0.0), *goal_time_[g]);
  }
  return all_done && last_goal && t >= *last_goal + sc_.scoring.linger_after_goal_s;
}

Result Run::run() {
  const double dt = 1.0 / sc_.timing.physics_rate_hz;
  start();
  const auto steps = static_cast<long long>(std::ceil(sc_.duration_s / dt));
  for (long long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    operator_events(t);
    for (auto& f : world_.frames_due(t)) {  // the camera's frames due now, one message for all robots
      if (options_.on_frame) options_.on_frame(f.measured);
      (void)robots_.deliver_poses(f.measured, t);
    }
    control_step(t);
    if (options_.record && record_.due(t)) record(t);
    // The wheels perform the duties through each robot's motor model (exact arcs, integrated lazily).
    world_.advance_to(t + dt);
    if (done(t)) break;
    if (options_.progress && k % 10000 == 0 && !options_.progress(t)) break;
  }
  if (options_.record) result_.metrics = compute_metrics(sc_, result_.samples);
  for (std::size_t i = 0; i < robots_.size(); ++i) {
    result_.metrics.rejected_pose_jumps += robots_.app(i).rejected_pose_jumps();
    result_.metrics.rejected_neighbour_jumps += robots_.app(i).rejected_neighbour_jumps();
    result_.metrics.clock_outliers += robots_.app(i).clock_outliers();
  }
  return std::move(result_);
}

}  // namespace

Simulator::Simulator(const Scenario& scenario) : sc_(scenario) {}

Result Simulator::run(const RunOptions& options) { return Run(sc_, options).run(); }

}  // namespace jetswarm::sim

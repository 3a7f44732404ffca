#include "jetswarm/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

namespace jetswarm::sim {

namespace {

using control::NeighbourInput;
using control::PoseStamped;
using control::RobotController;
using control::RobotInput;

struct Frame {
  double deliver_s;
  double capture_s;
  std::vector<Pose2> poses;
};

struct StateMsg {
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

Sample::Follower follower_sample(const control::FollowerSpec& spec, const Scenario& sc, const std::vector<Pose2>& truth,
                                 const std::vector<std::size_t>& index_of) {
  Sample::Follower f;
  f.id = spec.id;
  const double d = sc.robot.offset_d_m;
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

Simulator::Simulator(const Scenario& scenario) : sc_(scenario) {}

Result Simulator::run(const RunOptions& options) {
  const Scenario& sc = sc_;
  const std::size_t n = sc.robots.size();
  std::mt19937_64 rng(sc.seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);

  int max_id = 0;
  for (const auto& r : sc.robots) max_id = std::max(max_id, r.id);
  std::vector<std::size_t> index_of(static_cast<std::size_t>(max_id) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) index_of[static_cast<std::size_t>(sc.robots[i].id)] = i;

  std::vector<RobotController> controllers;
  std::vector<Pose2> truth;
  for (const auto& r : sc.robots) {
    controllers.emplace_back(r.id, sc.robot, sc.leader_params, sc.formation_gains);
    if (sc.formation) controllers.back().set_formation(*sc.formation);
    if (r.id == sc.leader_id) controllers.back().set_leader_task(sc.task, 0.0);
    truth.push_back(r.start);
  }
  // A scenario without a formation: only the leader moves.
  if (!sc.formation) {
    control::Formation alone;
    alone.leader_id = sc.leader_id;
    for (auto& c : controllers) c.set_formation(alone);
  }

  const double dt = 1.0 / sc.timing.physics_rate_hz;
  const double control_period = 1.0 / sc.timing.control_rate_hz;
  Ticker camera{1.0 / sc.camera.rate_hz, 0.0};
  Ticker record{control_period, 0.0};
  std::vector<Ticker> control_tick;
  std::vector<Ticker> state_tick;
  for (std::size_t i = 0; i < n; ++i) {
    // Robots are not synchronised: spread their control phases over one period.
    const double phase = control_period * static_cast<double>(i) / static_cast<double>(n);
    control_tick.push_back({control_period, phase});
    state_tick.push_back({1.0 / sc.timing.state_rate_hz, phase});
  }

  std::deque<Frame> frames_in_flight;
  std::vector<std::deque<StateMsg>> states_in_flight(n);
  std::vector<NeighbourInput> neighbours(n);
  for (std::size_t i = 0; i < n; ++i) neighbours[i].id = sc.robots[i].id;
  std::vector<control::RobotOutput> outputs(n);
  std::vector<control::WheelCommand> wheels(n);

  Result result;
  const std::size_t leader_index = index_of[static_cast<std::size_t>(sc.leader_id)];
  std::optional<double> goal_time;
  const auto steps = static_cast<long long>(std::ceil(sc.duration_s / dt));
  for (long long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * dt;

    // Camera: capture the truth with noise; deliver after the latency (one message for all robots).
    if (camera.due(t) && uniform(rng) >= sc.camera.drop_probability) {
      Frame f{t + sc.camera.latency_s, t, {}};
      for (const auto& p : truth)
        f.poses.push_back({p.x_m + sc.camera.noise_xy_m * gauss(rng), p.y_m + sc.camera.noise_xy_m * gauss(rng),
                           wrap_angle(p.heading_rad + sc.camera.noise_heading_rad * gauss(rng))});
      frames_in_flight.push_back(std::move(f));
    }
    while (!frames_in_flight.empty() && frames_in_flight.front().deliver_s <= t + 1e-12) {
      const Frame& f = frames_in_flight.front();
      for (std::size_t i = 0; i < n; ++i) neighbours[i].pose = PoseStamped{f.poses[i], f.capture_s};
      frames_in_flight.pop_front();
    }
    for (std::size_t i = 0; i < n; ++i) {
      auto& q = states_in_flight[i];
      while (!q.empty() && q.front().deliver_s <= t + 1e-12) {
        neighbours[i].applied = q.front().applied;
        neighbours[i].state_time_s = q.front().stamp_s;
        q.pop_front();
      }
    }

    // Control: each robot runs the firmware's step on what it has received.
    for (std::size_t i = 0; i < n; ++i) {
      if (!control_tick[i].due(t)) continue;
      RobotInput in;
      in.time_s = t;
      in.self = neighbours[i].pose;
      in.neighbours = neighbours;
      in.obstacles = sc.obstacles;
      outputs[i] = controllers[i].step(in);
      wheels[i] = outputs[i].wheels;
      if (i == leader_index && !goal_time && outputs[i].mode == control::Mode::GoalReached) goal_time = t;
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (state_tick[i].due(t))
        states_in_flight[i].push_back({t + sc.timing.bus_delay_s, t, outputs[i].wheels.applied});
    }

    if (options.record && record.due(t)) {
      Sample s;
      s.t_s = t;
      for (std::size_t i = 0; i < n; ++i)
        s.robots.push_back(
            {truth[i], outputs[i].wheels.applied, wheels[i].left_mps, wheels[i].right_mps, outputs[i].mode});
      const auto& lr = sc.robots[leader_index];
      s.leader_speed_mps =
          std::abs(control::from_wheels(lr.left_gain * wheels[leader_index].left_mps,
                                        lr.right_gain * wheels[leader_index].right_mps, sc.robot.half_separation_m)
                       .v_mps);
      if (const auto& ref = outputs[leader_index].leader.reference) {
        s.reference = ref;
        s.tracking = control::tracking_error(truth[leader_index], ref->pose);
      }
      if (sc.formation)
        for (const auto& spec : sc.formation->followers)
          s.followers.push_back(follower_sample(spec, sc, truth, index_of));
      result.samples.push_back(std::move(s));
    }

    // World: the wheels perform the command times their gain error; exact arc integration.
    for (std::size_t i = 0; i < n; ++i) {
      const auto& r = sc.robots[i];
      const Twist actual = control::from_wheels(r.left_gain * wheels[i].left_mps, r.right_gain * wheels[i].right_mps,
                                                sc.robot.half_separation_m);
      truth[i] = integrate_unicycle(truth[i], actual, dt);
    }

    if (goal_time && t >= *goal_time + sc.scoring.linger_after_goal_s) break;
    if (options.progress && k % 10000 == 0 && !options.progress(t)) break;
  }
  if (options.record) result.metrics = compute_metrics(sc, result.samples);
  return result;
}

Metrics compute_metrics(const Scenario& sc, const std::vector<Sample>& samples) {
  Metrics m;
  if (samples.empty()) return m;
  const std::size_t n = sc.robots.size();
  std::size_t leader_index = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (sc.robots[i].id == sc.leader_id) leader_index = i;
  m.simulated_s = samples.back().t_s;

  // Goal.
  if (const auto* goal = std::get_if<control::GoalTask>(&sc.task)) {
    for (const auto& s : samples) {
      if (s.robots[leader_index].mode == control::Mode::GoalReached) {
        m.goal_reached = true;
        m.time_to_goal_s = s.t_s;
        break;
      }
    }
    m.final_goal_error_m = (samples.back().robots[leader_index].truth.position() - goal->goal).norm();
  } else if (const auto* poly = std::get_if<control::PolylineReference>(&sc.task)) {
    const Vec2 end = poly->waypoints().back();
    m.final_goal_error_m = (samples.back().robots[leader_index].truth.position() - end).norm();
    m.goal_reached = *m.final_goal_error_m < 0.02;
    if (m.goal_reached) m.time_to_goal_s = poly->duration_s();
  }
  for (const auto& s : samples)
    m.leader_unreachable = m.leader_unreachable || s.robots[leader_index].mode == control::Mode::Unreachable;

  // Tracking (line and polyline references), after the scoring start.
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

  // Formation.
  if (sc.formation && !sc.formation->followers.empty()) {
    const std::size_t nf = sc.formation->followers.size();
    std::optional<double> last_above;
    double all2 = 0.0;
    double all_max = 0.0;
    std::size_t all_n = 0;
    double mov2 = 0.0;
    std::size_t mov_n = 0;
    std::vector<double> f2(nf, 0.0);
    std::vector<double> fmax(nf, 0.0);
    for (const auto& s : samples) {
      for (std::size_t j = 0; j < nf; ++j) {
        const double e = s.followers[j].error_m;
        if (e >= sc.scoring.settle_threshold_m) last_above = s.t_s;
        if (s.t_s < sc.scoring.start_s) continue;
        all2 += e * e;
        all_max = std::max(all_max, e);
        ++all_n;
        f2[j] += e * e;
        fmax[j] = std::max(fmax[j], e);
        if (s.leader_speed_mps > sc.scoring.moving_above_mps) {
          mov2 += e * e;
          ++mov_n;
        }
      }
    }
    if (!last_above) {
      m.formation_settle_time_s = 0.0;
    } else if (*last_above < samples.back().t_s) {
      m.formation_settle_time_s = *last_above + (samples[1].t_s - samples[0].t_s);
    }
    if (all_n > 0) {
      m.formation_rms_error_m = std::sqrt(all2 / static_cast<double>(all_n));
      m.formation_max_error_m = all_max;
      const double per = static_cast<double>(all_n / nf);
      for (std::size_t j = 0; j < nf; ++j)
        m.followers.push_back({sc.formation->followers[j].id, std::sqrt(f2[j] / per), fmax[j]});
    }
    if (mov_n > 0) m.formation_rms_moving_error_m = std::sqrt(mov2 / static_cast<double>(mov_n));
  }

  // Clearances and collisions (bodies by body_radius_m), counted as entries into contact.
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
        if (i == leader_index) m.min_leader_obstacle_clearance_m = std::min(m.min_leader_obstacle_clearance_m, gap);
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
  return m;
}

}  // namespace jetswarm::sim

#include "jetswarm/control/robot.hpp"

#include <algorithm>
#include <cmath>
#include <map>

namespace jetswarm::control {

double obstacle_reach_m(const LimitCycleParams& avoidance, const SafetyParams& safety, double footprint_m) {
  const double orbit = avoidance.lookahead_m + avoidance.robot_radius_m + avoidance.delta_m + footprint_m +
                       avoidance.entry_margin_m;  // limit_cycle.cpp: centre_dist - r_v < lookahead_m
  const double barrier = safety.range_m + safety.body_radius_m + 2.0 * safety.projection_d_m + safety.obstacle_margin_m;
  return std::max(orbit, barrier);  // safety.cpp: |P - c| <= range_m + r, P at d from the axle
}

const char* to_string(Mode m) {
  switch (m) {
    case Mode::Idle: return "idle";
    case Mode::Tracking: return "tracking";
    case Mode::GoingToGoal: return "going_to_goal";
    case Mode::Avoiding: return "avoiding";
    case Mode::GoalReached: return "goal_reached";
    case Mode::Unreachable: return "unreachable";
    case Mode::Formation: return "formation";
    case Mode::FormationFallback: return "formation_fallback";
    case Mode::Stale: return "stale";
    case Mode::Estop: return "estop";
    case Mode::External: return "external";
    case Mode::ExternalWaiting: return "external_waiting";
  }
  return "unknown";
}

namespace {

// Spatial culling before prediction: whether a robot seen at `seen` (its camera pose) can still be
// within the safety filter's cutoff of `self` (our pose predicted to now) once predicted to now.
// The prediction moves it along an arc of length |v| x horizon at most, and the offset points the
// filter compares lie d from each axle centre; so beyond cutoff + 2 d + that arc (plus a micron for
// rounding) the filter would drop it anyway and the step's output is the same without it.
bool may_constrain(const Vec2& self, const Vec2& seen, const Twist& motion, double horizon_s, const SafetyParams& p) {
  const double reach = robot_cutoff_m(p) + 2.0 * p.projection_d_m + std::abs(motion.v_mps) * horizon_s + 1e-6;
  return !((seen - self).squaredNorm() > reach * reach);  // NaN in, kept (the filter decides)
}

}  // namespace

RobotController::RobotController(int id, RobotParams robot, LeaderParams leader, FormationGains gains)
    : id_(id),
      robot_(robot),
      leader_(leader),
      goal_gains_(leader.goal),
      gains_(gains),
      safety_(robot.safety),
      bias_(robot.wheel_bias, robot.half_separation_m),
      stall_(robot.stall) {}

Twist single_integrator_to_unicycle(const Pose2& pose, double vx, double vy, double offset_m) {
  const double c = std::cos(pose.heading_rad);
  const double s = std::sin(pose.heading_rad);
  return {c * vx + s * vy, (-s * vx + c * vy) / offset_m};
}

void RobotController::set_external(std::optional<ExternalParams> external) {
  external_ = external;
  external_twist_ = {};
}

std::pair<Mode, Twist> RobotController::external_step(const RobotInput& in, const Pose2& self, double dt) {
  const auto& cmd = in.external;
  const double age = cmd ? in.time_s - cmd->received_s : 0.0;
  if (!cmd || !(age <= external_->command_timeout_s) || age < -external_->command_timeout_s) {
    external_twist_ = {};
    return {Mode::ExternalWaiting, {}};
  }
  const Twist want = cmd->single_integrator
                         ? single_integrator_to_unicycle(self, cmd->a, cmd->b, external_->si_offset_m)
                         : Twist{cmd->a, cmd->b};
  // Acceleration limits from the command applied last (the first step after a stop starts from rest).
  const double dv = external_->max_accel_mps2 * dt;
  const double dw = external_->max_ang_accel_radps2 * dt;
  external_twist_ = {std::clamp(want.v_mps, external_twist_.v_mps - dv, external_twist_.v_mps + dv),
                     std::clamp(want.w_radps, external_twist_.w_radps - dw, external_twist_.w_radps + dw)};
  return {Mode::External, external_twist_};
}

void RobotController::set_leader_task(LeaderTask task, double start_time_s) {
  leader_.set_task(std::move(task), start_time_s);
}

bool RobotController::fresh(const NeighbourInput& n, double now_s) const {
  return n.pose && n.state_time_s && now_s - n.pose->capture_time_s <= robot_.leader_timeout_s &&
         now_s - *n.state_time_s <= robot_.leader_timeout_s;
}

void RobotController::set_formation(const Formation& formation) {
  formation_ = formation;
  follower_.reset();
  reattached_.reset();
  is_leader_ = formation.leader_id == id_;
  if (const FollowerSpec* spec = formation.find(id_)) follower_.emplace(*spec, gains_, robot_.offset_d_m);
  max_turn_radps_ = std::numeric_limits<double>::infinity();
  if (is_leader_) {
    // The farthest set point that turns with the leader (world-frame bearings do not).
    double reach = 0.0;
    const std::map<int, Vec2> shape = formation_shape(formation, robot_.offset_d_m);
    for (const auto& spec : formation.followers) {
      const auto* lpsi = std::get_if<LPsiSpec>(&spec.law);
      if (lpsi != nullptr && lpsi->frame == BearingFrame::World) continue;
      if (const auto it = shape.find(spec.id); it != shape.end())
        reach = std::max(reach, (it->second + Vec2(robot_.offset_d_m, 0.0)).norm());
    }
    if (reach > 0.0) max_turn_radps_ = robot_.formation_turn_share * robot_.max_wheel_speed_mps / reach;
  }
  // The polar law's heading gain asks for the turn limit at formation_full_turn_rad of heading error.
  GoalGains goal = goal_gains_;
  goal.k_alpha_per_s = std::min(goal.k_alpha_per_s, max_turn_radps_ / robot_.formation_full_turn_rad);
  leader_.set_goal_gains(goal);
  footprint_ = formation_footprint(formation, robot_.offset_d_m, robot_.safety.body_radius_m);
  if (is_leader_ && leader_.params().avoidance.use_formation_footprint) {
    const Footprint& fp = footprint_;
    LimitCycleParams lc = leader_.params().avoidance;
    lc.footprint_left_m = fp.left_m;
    lc.footprint_right_m = fp.right_m;
    lc.footprint_behind_m = fp.behind_m;
    leader_.set_avoidance(lc);
  }
}

void RobotController::remember(double time_s, const Twist& applied) {
  double travel = 0.0;
  double yaw = 0.0;
  if (history_len_ > 0) {
    const Applied& last = history_[(history_head_ + history_.size() - 1) % history_.size()];
    const double dt = std::max(time_s - last.time_s, 0.0);
    travel = last.travel_m + last.twist.v_mps * dt;
    yaw = last.yaw_rad + last.twist.w_radps * dt;
  }
  history_[history_head_] = {time_s, applied, travel, yaw};
  history_head_ = (history_head_ + 1) % history_.size();
  history_len_ = std::min(history_len_ + 1, history_.size());
}

Pose2 RobotController::predict_self(const PoseStamped& m, double now_s) const {
  // Integrate the applied twists from the capture time to now, oldest first (each held until the next).
  Pose2 p = m.pose;
  double t = m.capture_time_s;
  for (std::size_t k = 0; k < history_len_; ++k) {
    const std::size_t idx = (history_head_ + history_.size() - history_len_ + k) % history_.size();
    const double start = history_[idx].time_s;
    const double end = k + 1 < history_len_ ? history_[(idx + 1) % history_.size()].time_s : now_s;
    const double from = std::max(start, t);
    const double to = std::min(end, now_s);
    if (to > from) {
      p = integrate_unicycle(p, history_[idx].twist, to - from);
      t = to;
    }
  }
  return p;
}

void RobotController::learn_wheel_bias(const PoseStamped& m) {
  // The distance and yaw performed up to the capture: the newest step at or before it, held since.
  for (std::size_t k = 0; k < history_len_; ++k) {
    const Applied& a = history_[(history_head_ + history_.size() - 1 - k) % history_.size()];
    if (a.time_s > m.capture_time_s) continue;
    const double dt = m.capture_time_s - a.time_s;
    bias_.observe(m.capture_time_s, m.pose.heading_rad, a.travel_m + a.twist.v_mps * dt,
                  a.yaw_rad + a.twist.w_radps * dt);
    return;
  }
}

RobotOutput RobotController::step(const RobotInput& in) {
  RobotOutput out;
  const double dt = last_step_s_ ? std::clamp(in.time_s - *last_step_s_, 0.0, 0.1) : 0.0;
  last_step_s_ = in.time_s;
  auto finish = [&](Mode mode, const Twist& cmd) {
    out.mode = mode;
    out.nominal = cmd;
    Twist safe = cmd;
    const bool moving_mode =
        mode != Mode::Estop && mode != Mode::Stale && mode != Mode::Idle && mode != Mode::ExternalWaiting;
    if (moving_mode && robot_.safety.enabled) {
      other_points_.clear();
      for (const auto& n : in.neighbours) {
        if (n.id == id_ || !n.pose) continue;
        const double age = in.time_s - n.pose->capture_time_s;
        if (age > robot_.leader_timeout_s) continue;
        const bool state_fresh = n.state_time_s && in.time_s - *n.state_time_s <= robot_.leader_timeout_s;
        const Twist motion = state_fresh ? n.applied : Twist{};
        const double horizon = std::clamp(age, 0.0, robot_.max_prediction_s);
        // Far robots cannot constrain this step: skipped before the (trigonometric) prediction. The
        // law's leaders are gathered above from all neighbours, whatever their distance.
        if (!may_constrain(out.estimate.position(), n.pose->pose.position(), motion, horizon, robot_.safety)) continue;
        other_points_.push_back(
            integrated_offset_point(n.pose->pose, motion, horizon, safety_.params().projection_d_m));
      }
      out.safety = safety_.filter_offset_points(out.estimate, cmd, other_points_, in.obstacles, in.time_s);
      safe = out.safety.twist;
    }
    // The wheels get the command that performs `safe` by the bias estimate; the state publishes what they
    // perform (followers feed it forward, and the pose prediction integrates it).
    out.wheels = to_wheels(bias_.compensate(safe), robot_.half_separation_m, robot_.max_wheel_speed_mps);
    out.wheels = drop_below_stop(out.wheels, robot_.wheel_stop_below_mps, robot_.half_separation_m);
    out.wheels.applied = bias_.performed(out.wheels.applied);
    out.wheel_bias_radpm = bias_.bias_radpm();
    remember(in.time_s, out.wheels.applied);
    return out;
  };

  // The e-stop and a stale own pose stop every task, the external one too (and its acceleration starts from 0).
  if (in.estop || !in.self) external_twist_ = {};
  if (in.estop) return finish(Mode::Estop, {});
  if (!in.self) return finish(Mode::Stale, {});
  out.pose_age_s = in.time_s - in.self->capture_time_s;
  if (out.pose_age_s > robot_.pose_timeout_s || out.pose_age_s < -robot_.pose_timeout_s) {
    external_twist_ = {};
    return finish(Mode::Stale, {});
  }
  learn_wheel_bias(*in.self);
  out.estimate = predict_self(*in.self, in.time_s);
  if (external_) {
    const auto [mode, twist] = external_step(in, out.estimate, dt);
    return finish(mode, twist);
  }

  if (follower_) {
    std::array<LeaderState, 2> leaders{};
    // Fills `leaders` for a spec; false when any of its leaders' pose or state is missing or stale.
    auto gather = [&](const FollowerSpec& spec) {
      const std::vector<int> ids = spec.leaders();
      for (std::size_t k = 0; k < ids.size(); ++k) {
        const auto it = std::find_if(in.neighbours.begin(), in.neighbours.end(),
                                     [&](const NeighbourInput& n) { return n.id == ids[k]; });
        if (it == in.neighbours.end() || !fresh(*it, in.time_s)) return false;
        // Predict the leader through the camera latency with the twist it says it applies.
        const double horizon = std::clamp(in.time_s - it->pose->capture_time_s, 0.0, robot_.max_prediction_s);
        leaders[k] = {integrate_unicycle(it->pose->pose, it->applied, horizon), it->applied};
      }
      return true;
    };
    FollowerController* active = &*follower_;
    if (gather(follower_->spec())) {
      reattached_.reset();
    } else {
      // A leader is lost: re-attach (l-psi) to the nearest live robot of the formation instead of stopping.
      if (!reattached_ || !gather(reattached_->spec())) {
        reattached_.reset();
        std::vector<LiveRobot> live;
        for (const auto& n : in.neighbours)
          if (n.id != id_ && fresh(n, in.time_s)) live.push_back({n.id, n.pose->pose.position()});
        const auto spec = reattach_spec(formation_, id_, live, out.estimate.position(), robot_.offset_d_m);
        if (!spec) return finish(Mode::Stale, {});
        reattached_.emplace(*spec, gains_, robot_.offset_d_m);
        if (!gather(reattached_->spec())) return finish(Mode::Stale, {});
      }
      active = &*reattached_;
      out.reattached_to = reattached_->spec().leaders().front();
    }
    const auto f = active->update(out.estimate, std::span(leaders.data(), active->spec().leaders().size()), dt);
    out.target_point = f.target_point;
    return finish(f.fallback || out.reattached_to ? Mode::FormationFallback : Mode::Formation, f.twist);
  }
  if (!is_leader_) return finish(Mode::Idle, {});

  out.leader = leader_.update(out.estimate, in.time_s, in.obstacles);
  const Mode mode = leader_mode(out.leader);
  // Another group with the right of way crossing ahead: slow down (curvature kept) so the formation meets its
  // band only once it has crossed; below what the drive performs, hold (waiting is not a stall).
  bool held = false;
  if (out.leader.twist.v_mps > 0.0) {
    const YieldLimit y = yield_to_groups(in, out.estimate, out.leader.twist.v_mps);
    if (y.speed_mps < out.leader.twist.v_mps) {
      out.yielding_to = y.yielding_to;
      const double floor = robot_.turn_wheel_floor_factor * robot_.wheel_stop_below_mps;
      const double scale = y.speed_mps < floor ? 0.0 : y.speed_mps / out.leader.twist.v_mps;
      out.leader.twist = {out.leader.twist.v_mps * scale, out.leader.twist.w_radps * scale};
      held = scale == 0.0;
    }
  }
  out.stalled = stall_.update(in.time_s, in.self->pose, !held && leader_should_move(mode, out.leader));
  out.stalls = stall_.count();
  // A wide formation's outer robots cannot swing faster; a stall lifts the limit to what the drive performs.
  const TurnLimit limit{max_turn_radps_, robot_.turn_wheel_floor_factor * robot_.wheel_stop_below_mps,
                        robot_.half_separation_m};
  const LimitedTurn turn = limit_turn(out.leader.twist, limit, target_distance_m(out.estimate), out.stalled);
  out.leader.twist = turn.twist;
  out.turn_limited = turn.limited;
  out.turn_on_arc = turn.on_arc;
  return finish(mode, out.leader.twist);
}

YieldLimit RobotController::yield_to_groups(const RobotInput& in, const Pose2& self, double speed_mps) {
  if (!(robot_.yield.range_m > 0.0)) return {};
  crossing_.clear();
  const double range2 = robot_.yield.range_m * robot_.yield.range_m;
  for (const auto& n : in.neighbours) {
    if (n.id == id_ || !n.right_of_way || !fresh(n, in.time_s)) continue;
    if (!((n.pose->pose.position() - self.position()).squaredNorm() <= range2)) continue;
    const double horizon = std::clamp(in.time_s - n.pose->capture_time_s, 0.0, robot_.max_prediction_s);
    const Pose2 p = integrate_unicycle(n.pose->pose, n.applied, horizon);
    const CrossingRobot r{n.id, p.position(), n.applied.v_mps * Vec2(std::cos(p.heading_rad), std::sin(p.heading_rad))};
    // Classified once, when it comes into range (right_of_way.hpp, comes_across); forgotten once out of it.
    // A robot standing still is classified once it moves (a held group may start across the path).
    if (!comes_across_.contains(n.id) && !(r.velocity_mps.norm() >= robot_.yield.min_speed_mps)) continue;
    auto [it, first] = comes_across_.try_emplace(n.id, Classified{false, in.time_s});
    if (first) it->second.across = comes_across(self, footprint_, r, robot_.yield);
    it->second.seen_s = in.time_s;
    if (it->second.across) crossing_.push_back(r);
  }
  std::erase_if(comes_across_, [&](const auto& kv) { return kv.second.seen_s != in.time_s; });
  return yield_limit(self, footprint_, robot_.safety.body_radius_m, speed_mps, crossing_, robot_.yield);
}

Mode RobotController::leader_mode(const LeaderController::Output& o) const {
  if (o.unreachable) return Mode::Unreachable;
  if (o.goal_reached) return Mode::GoalReached;
  if (o.avoidance.active) return Mode::Avoiding;
  if (o.reference) return Mode::Tracking;
  if (std::holds_alternative<GoalTask>(leader_.task())) return Mode::GoingToGoal;
  return Mode::Idle;
}

bool RobotController::leader_should_move(Mode mode, const LeaderController::Output& o) const {
  if (mode == Mode::GoingToGoal || mode == Mode::Avoiding) return true;
  if (mode != Mode::Tracking || !o.reference) return false;
  // A reference at its end stands still: the leader should move only while it is away from it.
  const GoalGains& g = leader_.params().goal;
  const double away = std::hypot(o.error.along_m, o.error.lateral_m);
  return o.reference->twist.v_mps != 0.0 || away > g.tolerance_m + g.release_margin_m;
}

double RobotController::target_distance_m(const Pose2& self) const {
  if (const auto* goal = std::get_if<GoalTask>(&leader_.task())) return (goal->goal - self.position()).norm();
  // A path's end is driven to as a goal (leader.cpp), so an arc must not circle it either.
  if (const auto* path = std::get_if<PolylineReference>(&leader_.task()))
    return (path->waypoints().back() - self.position()).norm();
  return std::numeric_limits<double>::infinity();  // a line goes on beyond any turn
}

}  // namespace jetswarm::control

#include "jetswarm/control/leader.hpp"

namespace jetswarm::control {

LeaderController::LeaderController(LeaderParams params) : params_(params), avoider_(params.avoidance) {}

void LeaderController::set_task(LeaderTask task, double start_time_s) {
  task_ = std::move(task);
  start_time_s_ = start_time_s;
  avoider_.reset();
  reached_ = false;
  away_since_s_.reset();
}

LeaderController::Output LeaderController::update(const Pose2& self, double time_s, std::span<const Circle> obstacles) {
  Output out;
  const double t = time_s - start_time_s_;
  if (const auto* line = std::get_if<LineReference>(&task_)) {
    out.reference = line->at(t);
  } else if (const auto* poly = std::get_if<PolylineReference>(&task_)) {
    out.reference = poly->at(t);
  }
  if (out.reference) {
    out.error = tracking_error(self, out.reference->pose);
    out.twist = kanayama(out.error, out.reference->twist, params_.tracking);
    return out;
  }
  const auto* goal = std::get_if<GoalTask>(&task_);
  if (goal == nullptr) return out;  // idle: stopped

  const double distance = (goal->goal - self.position()).norm();
  if (reached_) {
    // Latched: released only when held beyond the release radius (pushed away), never by an outlier.
    const GoalGains& g = params_.goal;
    const bool away = distance > g.tolerance_m + g.release_margin_m;
    if (!away) {
      away_since_s_.reset();
    } else if (!away_since_s_) {
      away_since_s_ = time_s;
    }
    if (!away || time_s - *away_since_s_ < g.release_after_s) {
      out.goal_reached = true;
      return out;
    }
    reached_ = false;
    away_since_s_.reset();
  }
  out.avoidance = avoider_.update(self, goal->goal, obstacles);
  if (out.avoidance.unreachable) {
    out.unreachable = true;
    return out;  // stopped: the operator must change the goal
  }
  const GoalCommand cmd = go_to_goal(self, out.avoidance.heading_rad, out.avoidance.curvature_per_m, distance,
                                     goal->speed_mps, params_.goal);
  reached_ = cmd.reached;
  out.goal_reached = cmd.reached;
  out.twist = cmd.twist;
  return out;
}

}  // namespace jetswarm::control

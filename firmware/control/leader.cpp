#include "jetswarm/control/leader.hpp"

namespace jetswarm::control {

namespace {

// The reference of a line or path task at path time tau (nullopt for other tasks).
std::optional<Reference> reference_at(const LeaderTask& task, double tau_s) {
  if (const auto* line = std::get_if<LineReference>(&task)) return line->at(tau_s);
  if (const auto* poly = std::get_if<PolylineReference>(&task)) return poly->at(tau_s);
  return std::nullopt;
}

}  // namespace

LeaderController::LeaderController(LeaderParams params) : params_(params), avoider_(params.avoidance) {}

void LeaderController::set_task(LeaderTask task, double start_time_s) {
  task_ = std::move(task);
  start_time_s_ = start_time_s;
  avoider_.reset();
  reached_ = false;
  away_since_s_.reset();
}

LeaderController::Output LeaderController::track(const Pose2& self, double time_s, std::span<const Circle> obstacles) {
  const double tau = time_s - start_time_s_;
  if (const auto* poly = std::get_if<PolylineReference>(&task_); poly && tau >= poly->duration_s()) {
    // The path's end stands still, where Kanayama's law (every correction times v_r) cannot correct a
    // heading or lateral error: a leader still away from it (a formation slowed at a corner) goes there as to a goal.
    Output out = drive_to(self, poly->waypoints().back(), poly->speed_mps(), time_s, obstacles);
    out.reference = poly->at(tau);
    out.error = tracking_error(self, out.reference->pose);
    return out;
  }
  Output out;
  out.reference = reference_at(task_, tau);
  out.error = tracking_error(self, out.reference->pose);
  out.twist = kanayama(out.error, out.reference->twist, params_.tracking);
  return out;
}

LeaderController::Output LeaderController::drive_to(const Pose2& self, const Vec2& goal, double speed_mps,
                                                    double time_s, std::span<const Circle> obstacles) {
  Output out;
  const double distance = (goal - self.position()).norm();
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
  out.avoidance = avoider_.update(self, goal, obstacles);
  if (out.avoidance.unreachable) {
    out.unreachable = true;
    return out;  // stopped: the operator must change the goal
  }
  const GoalCommand cmd =
      go_to_goal(self, out.avoidance.heading_rad, out.avoidance.curvature_per_m, distance, speed_mps, params_.goal);
  reached_ = cmd.reached;
  out.goal_reached = cmd.reached;
  out.twist = cmd.twist;
  return out;
}

LeaderController::Output LeaderController::update(const Pose2& self, double time_s, std::span<const Circle> obstacles) {
  if (std::holds_alternative<LineReference>(task_) || std::holds_alternative<PolylineReference>(task_))
    return track(self, time_s, obstacles);
  const auto* goal = std::get_if<GoalTask>(&task_);
  if (goal == nullptr) return {};  // idle: stopped

  return drive_to(self, goal->goal, goal->speed_mps, time_s, obstacles);
}

}  // namespace jetswarm::control

#include "jetswarm/bus/fusion.hpp"

#include <algorithm>
#include <cmath>

namespace jetswarm::bus {

namespace {

// Whether two (position, stamp) pairs of one robot can both be right: the fusion header's gate.
bool agree(const RobotPose& a, double a_s, const RobotPose& b, double b_s) {
  const double allowed = kDisagree_m + kMaxSightingSpeed_mps * std::abs(a_s - b_s);
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m) <= allowed;
}

template <class Sightings>
bool consistent(const Sightings& live) {
  for (std::size_t i = 0; i < live.size(); ++i)
    for (std::size_t j = i + 1; j < live.size(); ++j)
      if (!agree(live[i]->pose, live[i]->capture_s, live[j]->pose, live[j]->capture_s)) return false;
  return true;
}

// The quality-weighted mean of pose and stamp; `r` gives the fields not fused.
template <class Sightings>
FusedPose blend(const Sightings& live, const RobotPose& r) {
  double newest = -1e300;
  for (const auto* s : live) newest = std::max(newest, s->capture_s);
  double w_sum = 0.0, x = 0.0, y = 0.0, c = 0.0, sn = 0.0, t = 0.0, best = 0.0;
  for (const auto* s : live) {
    const double w = std::max(s->pose.quality, kMinFuseWeight);
    w_sum += w;
    x += w * s->pose.x_m;
    y += w * s->pose.y_m;
    c += w * std::cos(s->pose.heading_rad);
    sn += w * std::sin(s->pose.heading_rad);
    t += w * (s->capture_s - newest);  // relative: no precision lost on large stamps
    best = std::max(best, s->pose.quality);
  }
  FusedPose f;
  f.pose = r;
  f.pose.x_m = x / w_sum;
  f.pose.y_m = y / w_sum;
  f.pose.heading_rad = std::atan2(sn, c);
  f.pose.quality = best;
  f.capture_time_s = newest + t / w_sum;
  f.cameras = static_cast<int>(live.size());
  return f;
}

}  // namespace

std::optional<FusedPose> PoseFusion::take(std::uint16_t camera, const RobotPose& r, double capture_s) {
  auto& robot = *robots_.find_or_add(r.id);  // a uint16 id: always in the table's range
  auto& seen = robot.seen;
  const auto mine = std::find_if(seen.begin(), seen.end(), [&](const Sighting& s) { return s.camera == camera; });
  if (r.lost) {
    if (mine != seen.end()) seen.erase(mine);
    return std::nullopt;
  }
  // Field by field into place: an aggregate temporary copied over was a third of this function at 100
  // robots (partial overlaps of its stores and reloads).
  if (mine != seen.end()) {
    mine->pose = r;
    mine->capture_s = capture_s;
    mine->refused = false;
  } else {
    seen.push_back({camera, r, capture_s});
  }
  if (seen.size() == 1) {  // one camera: its pose, unchanged
    FusedPose& last = robot.last ? *robot.last : robot.last.emplace();
    last.pose = r;
    last.capture_time_s = capture_s;
    last.cameras = 1;
    return robot.last;
  }
  const auto within = live(robot);
  if (consistent(within)) return robot.last = blend(within, r);
  return choose(robot, within, r);
}

std::vector<PoseFusion::Sighting*> PoseFusion::live(Robot& robot) const {
  double newest = -1e300;
  for (const auto& s : robot.seen) newest = std::max(newest, s.capture_s);
  std::vector<Sighting*> within;
  for (auto& s : robot.seen)
    if (newest - s.capture_s <= window_s_) within.push_back(&s);
  return within;
}

std::optional<FusedPose> PoseFusion::choose(Robot& robot, const std::vector<Sighting*>& live, const RobotPose& r) {
  // Keep what agrees with where the robot was: a camera that just started disagreeing loses to the history.
  std::vector<Sighting*> kept;
  if (robot.last)
    for (auto* s : live)
      if (agree(s->pose, s->capture_s, robot.last->pose, robot.last->capture_time_s)) kept.push_back(s);
  if (kept.empty() || kept.size() == live.size() || !consistent(kept)) {
    for (auto* s : live) refuse(*s);
    FusedPose lost = robot.last.value_or(FusedPose{r, live.front()->capture_s, 0});
    lost.pose.lost = true;
    lost.cameras = 0;
    return lost;
  }
  for (auto* s : live)
    if (std::find(kept.begin(), kept.end(), s) == kept.end()) refuse(*s);
  return robot.last = blend(kept, r);
}

void PoseFusion::refuse(Sighting& s) {
  if (s.refused) return;
  s.refused = true;
  ++disagreements_[s.camera];
  ++disagreements_total_;
}

std::size_t PoseFusion::cameras_of(std::uint16_t id) const {
  const Robot* robot = robots_.find(id);
  return robot ? robot->seen.size() : 0;
}

std::vector<FusedPose> FrameFusion::take(const Poses& frame) {
  std::vector<FusedPose> out;
  out.reserve(frame.robots.size());
  for (const auto& r : frame.robots) {
    if (auto f = fusion_.take(frame.camera_id, r, frame.capture_time_s)) {
      out.push_back(*f);
    } else if (fusion_.cameras_of(r.id) == 0) {
      out.push_back({r, frame.capture_time_s, 0});  // lost everywhere: as this camera reports it
    }
  }
  return out;
}

namespace {

/// The smallest circle holding both.
Circle enclose(const Circle& a, const Circle& b) {
  const double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
  const double d = std::hypot(dx, dy);
  if (d + b.radius_m <= a.radius_m) return a;
  if (d + a.radius_m <= b.radius_m) return b;
  const double r = 0.5 * (d + a.radius_m + b.radius_m);
  const double k = (r - a.radius_m) / d;  // d > 0 here: otherwise one holds the other
  return {a.x_m + k * dx, a.y_m + k * dy, r};
}

}  // namespace

std::vector<Circle> merge_obstacles(std::span<const std::vector<Circle>> per_camera, double merge_m) {
  std::vector<Circle> out;
  for (std::size_t cam = 0; cam < per_camera.size(); ++cam) {
    const std::size_t before = out.size();  // circles of this camera are never merged with each other
    for (const auto& c : per_camera[cam]) {
      std::size_t best = before;
      double best_d = merge_m;
      for (std::size_t i = 0; i < before; ++i) {
        const double d = std::hypot(out[i].x_m - c.x_m, out[i].y_m - c.y_m);
        if (d <= best_d) {
          best_d = d;
          best = i;
        }
      }
      if (best < before)
        out[best] = enclose(out[best], c);
      else
        out.push_back(c);
    }
  }
  return out;
}

const std::vector<Circle>& ObstacleFusion::take(const Obstacles& o) {
  lists_[o.camera_id] = o.circles;
  std::vector<std::vector<Circle>> lists;
  lists.reserve(lists_.size());
  for (const auto& [cam, l] : lists_) lists.push_back(l);
  merged_ = merge_obstacles(lists, merge_m_);
  return merged_;
}

}  // namespace jetswarm::bus

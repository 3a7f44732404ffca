// Several cameras, one floor frame (issue 16): every reader of `poses` and `obstacles` fuses what the cameras
// publish through this one library, so each robot has one pose and each obstacle one entry however many
// cameras see it, without a fusing process in between (docs/ARCHITECTURE.md, "Several cameras").
//
// Poses: each camera's latest sighting of a robot is kept; the fused pose is the mean of the sightings
// captured within kFuseWindow_s of the newest one, weighted by their quality (swarm-vision fades a tag's
// quality to 0 as it nears the image border: docs/VISION.md), and stamped with the same weighted mean of their
// capture times. Under constant velocity that mean of (pose, stamp) pairs lies on the robot's path, so the
// fused pose is continuous across an overlap strip although the cameras are not synchronised: it blends from
// one camera's calibration to the other's as the weights cross. One camera alone: its pose, unchanged.
//
// Obstacles: each camera's list is its complete list (the broker latches one per camera); circles of
// different cameras whose centres lie within kObstacleMerge_m are one obstacle: the smallest circle holding
// both (safety errs wide).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::bus {

/// Sightings of one robot by two cameras captured further apart than this are not fused (the older is
/// ignored); at 30 Hz a camera's newest frame is at most 33 ms older than another's.
inline constexpr double kFuseWindow_s = 0.1;
/// Quality below this counts as this much in the weighting, so a lone sighting at the border still counts.
inline constexpr double kMinFuseWeight = 1e-3;
/// Two cameras' obstacle circles with centres closer than this are one obstacle.
inline constexpr double kObstacleMerge_m = 0.15;

/// One robot's pose after fusion: `pose` in the floor frame (id, quality = the best sighting's, lost false),
/// `capture_time_s` the weighted mean of the fused sightings' stamps (the clock the caller gave them in).
struct FusedPose {
  RobotPose pose;
  double capture_time_s = 0.0;
  int cameras = 0;  // sightings fused
};

class PoseFusion {
 public:
  explicit PoseFusion(double window_s = kFuseWindow_s) : window_s_(window_s) {}

  /// Camera `camera`'s sighting of robot `r.id`, captured at `capture_s` (one clock for every camera: the
  /// caller converts). A lost sighting drops that camera's entry and gives nullopt (keep the last pose and
  /// let it age); otherwise the robot's fused pose.
  std::optional<FusedPose> take(std::uint16_t camera, const RobotPose& r, double capture_s);
  /// Forgets a robot (it left the floor).
  void forget(std::uint16_t id) { robots_.erase(id); }
  /// Cameras with a sighting of `id` kept.
  std::size_t cameras_of(std::uint16_t id) const;

 private:
  struct Sighting {
    std::uint16_t camera = 0;
    RobotPose pose;
    double capture_s = 0.0;
  };
  double window_s_;
  std::map<std::uint16_t, std::vector<Sighting>> robots_;  // a few cameras per robot: a vector each
};

/// Fuses whole frames: every robot of a `poses` message, as the recorder, the dashboard and the scoring read
/// them. Gives one entry per robot the frame names (a lost one: the camera's last known pose, lost = true,
/// when no other camera has a live sighting; omitted when another has, since that camera's frames carry it).
class FrameFusion {
 public:
  explicit FrameFusion(double window_s = kFuseWindow_s) : fusion_(window_s) {}
  /// The frame's robots after fusion, in the frame's order.
  std::vector<FusedPose> take(const Poses& frame);

 private:
  PoseFusion fusion_;
};

/// Merges cameras' obstacle lists (each a camera's complete list): one circle per obstacle.
std::vector<Circle> merge_obstacles(std::span<const std::vector<Circle>> per_camera, double merge_m = kObstacleMerge_m);

/// Keeps each camera's latest `obstacles` list and their merge.
class ObstacleFusion {
 public:
  explicit ObstacleFusion(double merge_m = kObstacleMerge_m) : merge_m_(merge_m) {}
  /// Replaces the list of `o.camera_id`; returns the merged list of every camera.
  const std::vector<Circle>& take(const Obstacles& o);
  const std::vector<Circle>& merged() const { return merged_; }

 private:
  double merge_m_;
  std::map<std::uint16_t, std::vector<Circle>> lists_;
  std::vector<Circle> merged_;
};

}  // namespace jetswarm::bus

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
// Disagreement (issue 30): two sightings within the window farther apart than kDisagree_m plus
// kMaxSightingSpeed_mps times their stamp difference disagree (a camera's calibration is off, or it took
// another tag for this one); their mean would be a place neither camera saw. Then the sightings that agree
// (the same gate) with the robot's previous fused pose are fused and the others refused; when none or all of
// them do, every sighting is refused and the robot is lost for that take (pose: its previous fused pose).
// Each refused sighting counts once against its camera (disagreements()).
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

#include "jetswarm/bus/id_table.hpp"
#include "jetswarm/bus/messages.hpp"

namespace jetswarm::bus {

/// Sightings of one robot by two cameras captured further apart than this are not fused (the older is
/// ignored); at 30 Hz a camera's newest frame is at most 33 ms older than another's.
inline constexpr double kFuseWindow_s = 0.1;
/// Two sightings of one robot farther apart than this plus the motion below disagree: calibrations agree to a few
/// mm (docs/VISION.md), and sightings a wheel base (0.1 m) apart are not one robot's calibration error.
inline constexpr double kDisagree_m = 0.1;
/// The motion allowed between two sightings' stamps: twice a JetBot's top speed, so driving never disagrees.
inline constexpr double kMaxSightingSpeed_mps = 1.0;
/// Quality below this counts as this much in the weighting, so a lone sighting at the border still counts.
inline constexpr double kMinFuseWeight = 1e-3;
/// Two cameras' obstacle circles with centres closer than this are one obstacle.
inline constexpr double kObstacleMerge_m = 0.15;

/// One robot's pose after fusion: `pose` in the floor frame (id, quality = the best sighting's, lost false),
/// `capture_time_s` the weighted mean of the fused sightings' stamps (the clock the caller gave them in).
/// Sightings that disagree and none chosen: lost true, cameras 0, the previous fused pose and its stamp.
struct FusedPose {
  RobotPose pose;
  double capture_time_s = 0.0;
  int cameras = 0;  // sightings fused
};

class PoseFusion {
 public:
  explicit PoseFusion(double window_s = kFuseWindow_s) : window_s_(window_s) {}

  /// Camera `camera`'s sighting of robot `r.id`, captured at `capture_s` (one clock for every camera: the
  /// caller converts: clock_sync.hpp). A lost sighting drops that camera's entry and gives nullopt (keep the
  /// last pose and let it age); otherwise the robot's fused pose (lost: the sightings disagree).
  std::optional<FusedPose> take(std::uint16_t camera, const RobotPose& r, double capture_s);
  /// Forgets a robot (it left the floor).
  void forget(std::uint16_t id) { robots_.erase(id); }
  /// Cameras with a sighting of `id` kept.
  std::size_t cameras_of(std::uint16_t id) const;
  /// Each camera's sightings refused because they disagreed with another camera's (cameras never refused: absent).
  const std::map<std::uint16_t, std::uint64_t>& disagreements() const { return disagreements_; }
  /// The sum of disagreements(): a caller compares it around take() to log.
  std::uint64_t disagreements_total() const { return disagreements_total_; }

 private:
  struct Sighting {
    std::uint16_t camera = 0;
    RobotPose pose;
    double capture_s = 0.0;
    bool refused = false;  // counted once
  };
  struct Robot {
    std::vector<Sighting> seen;  // a few cameras per robot: a vector
    std::optional<FusedPose> last;
  };
  std::vector<Sighting*> live(Robot& robot) const;
  std::optional<FusedPose> choose(Robot& robot, const std::vector<Sighting*>& live, const RobotPose& r);
  void refuse(Sighting& s);
  double window_s_;
  IdTable<Robot> robots_;  // a lookup per sighting: by id, not a tree walk
  std::map<std::uint16_t, std::uint64_t> disagreements_;
  std::uint64_t disagreements_total_ = 0;
};

/// Fuses whole frames: every robot of a `poses` message, as the recorder, the dashboard and the scoring read
/// them. Gives one entry per robot the frame names (a lost one: the camera's last known pose, lost = true,
/// when no other camera has a live sighting; omitted when another has, since that camera's frames carry it;
/// one whose sightings disagree with none chosen: its previous fused pose, lost = true, cameras 0).
class FrameFusion {
 public:
  explicit FrameFusion(double window_s = kFuseWindow_s) : fusion_(window_s) {}
  /// The frame's robots after fusion, in the frame's order (`frame.capture_time_s` on the caller's one clock).
  std::vector<FusedPose> take(const Poses& frame);
  const PoseFusion& poses() const { return fusion_; }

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

// The per-frame pipeline of swarm-vision: colour tags (paper Section 3, eqs 2-6) or ArUco markers to
// metric robot poses, obstacle circles, and a tracker per robot. Pure computation: frames and their
// capture times go in, poses come out; no threads, sockets or clocks (the simulator calls it directly).
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/vision/camera.hpp"
#include "jetswarm/vision/config.hpp"

namespace jetswarm::vision {

/// What one frame gave.
struct FrameResult {
  std::uint16_t camera_id = 0;  // the config's [camera] id, in both messages
  std::uint64_t frame_seq = 0;
  double capture_time_s = 0.0;
  /// One entry per configured robot, in config order: detected ones with lost = false; the others
  /// with lost = true, their last known pose and a quality that decays to 0 over lost_after_s.
  std::vector<bus::RobotPose> poses;
  /// The current obstacle list (the last one found when this frame did not look for obstacles).
  std::vector<bus::Circle> obstacles;
  /// True when `obstacles` differs from the previous list by more than obstacles.change_m (and on
  /// the first search): publish it then (the topic is latched).
  bool obstacles_changed = false;
  bool full_frame_search = false;  // this frame searched the whole image (acquisition)
  /// The frame was not the pipeline's size or not CV_8UC3: nothing was searched, every robot is
  /// reported as if undetected (swarm-vision's FrameSizeGate keeps such frames away).
  bool refused = false;
  double process_time_s = 0.0;  // time spent in process(), by the steady clock

  bus::Poses poses_message() const;
  bus::Obstacles obstacles_message() const;
};

/// Counters for health reporting.
struct PipelineStats {
  std::uint64_t frames = 0;
  std::uint64_t full_frame_searches = 0;
  std::uint64_t window_searches = 0;
  std::uint64_t detections = 0;
  std::uint64_t rejected_jumps = 0;  // detections farther than the robot can have moved
  std::uint64_t tracks_dropped = 0;  // robots undetected for longer than lost_after_s
  std::uint64_t refused_frames = 0;  // frames of another size or type than the camera model's
};

class Pipeline {
 public:
  Pipeline(const CameraModel& camera, const FloorFrame& floor, const VisionConfig& config);
  ~Pipeline();
  Pipeline(Pipeline&&) noexcept;
  Pipeline& operator=(Pipeline&&) noexcept;

  /// Processes one BGR frame (CV_8UC3, the camera model's size) captured at capture_time_s (the
  /// host's steady clock, seconds). Times must not go backwards. Another size or type is refused
  /// (FrameResult::refused), never an exception.
  FrameResult process(const cv::Mat& bgr, double capture_time_s);

  /// Search the whole frame for robots every frame, as the paper does (benchmarks, debugging);
  /// obstacles keep their period_frames.
  void set_always_full_frame(bool on);
  /// Forgets every track (the next frame acquires from scratch).
  void reset();

  const PipelineStats& stats() const;
  const FloorMapper& mapper() const;
  const VisionConfig& config() const;
  /// The image windows the last frame examined at full resolution (for --show).
  const std::vector<cv::Rect>& last_windows() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One line of JSON (no newline) for --poses-out: {"frame": source_index, "seq", "stamp_s",
/// "refused", "robots": [{"id", "x_m", "y_m", "heading_rad", "quality", "lost"}], "obstacles":
/// [{"x_m", "y_m", "radius_m"}]}.
std::string poses_json_line(const FrameResult& result, std::uint64_t source_index);

/// OpenCV's predefined ArUco dictionary by name ("DICT_4X4_50", ...), or -1.
int aruco_dictionary_id(const std::string& name);

}  // namespace jetswarm::vision

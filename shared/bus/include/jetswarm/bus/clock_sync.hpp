// Each camera PC stamps its frames with its own clock: every reader that fuses several cameras maps the stamps
// into its own clock first (fusion.hpp compares stamps of different cameras). One class for the robots
// (swarm-fw's RobotApp) and the viewers (swarmctl watch, the dashboard); the Python API's port is
// python/jetswarm/clock_sync.py, kept equal by tests/bus/fusion_vectors.json ("clock_cases").
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <utility>

namespace jetswarm::bus {

/// Maps the camera PC's capture timestamps into this reader's monotonic clock.
/// `shared`: the same clock (one host: swarm-sim world, tests). `estimate`: offset = the smallest
/// (arrival - capture) over a sliding window, which absorbs the smallest network latency (a few ms).
/// Outliers are refused: a sample whose offset is more than kOutlierBound_s from the median of the last
/// kMedianSamples offsets never enters the window (one pose stamped 1 h ahead must not make every pose
/// look 1 h old for the whole window), and samples the median has left behind are dropped, so a real
/// clock step (the camera PC restarted) is followed once half the recent samples agree on it.
class ClockSync {
 public:
  enum class Mode { shared, estimate };
  static constexpr std::size_t kMedianSamples = 15;  // half a second of poses at 30 Hz
  static constexpr double kOutlierBound_s = 0.25;    // also: how far in the future a shared stamp may be
  explicit ClockSync(Mode mode = Mode::shared, double window_s = 10.0) : mode_(mode), window_s_(window_s) {}
  /// Records one capture stamp that arrived at local time now_s. False for an outlier: the caller
  /// ignores that message's poses.
  bool observe(double capture_remote_s, double now_s);
  double to_local(double remote_s) const;
  std::optional<double> offset_s() const;
  Mode mode() const { return mode_; }
  std::uint64_t outliers() const { return outliers_; }

 private:
  Mode mode_;
  double window_s_;
  std::deque<std::pair<double, double>> samples_;  // (arrival, arrival - capture), offsets increasing
  std::deque<double> recent_;                      // the newest offsets, outliers included
  std::uint64_t outliers_ = 0;
};

/// One ClockSync per camera, as a viewer keeps them. Viewers use `estimate` by default: an operator's PC need not
/// share the cameras' clock, and on one host the estimate is that clock plus the smallest latency.
class CameraClocks {
 public:
  explicit CameraClocks(ClockSync::Mode mode = ClockSync::Mode::estimate) : mode_(mode) {}
  /// Camera `camera`'s capture stamp on the local clock, for a frame that arrived at `now_s`; nullopt for an
  /// outlier (the frame's poses are not fused: the robots refuse them too).
  std::optional<double> to_local(std::uint16_t camera, double capture_s, double now_s);
  const std::map<std::uint16_t, ClockSync>& clocks() const { return clocks_; }

 private:
  ClockSync::Mode mode_;
  std::map<std::uint16_t, ClockSync> clocks_;
};

}  // namespace jetswarm::bus

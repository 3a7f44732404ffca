#include "jetswarm/bus/clock_sync.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace jetswarm::bus {

bool ClockSync::observe(double capture_remote_s, double now_s) {
  if (mode_ == Mode::shared) {
    // One clock: a stamp from the future is wrong (a pose from then would never go stale).
    const bool ok = capture_remote_s <= now_s + kOutlierBound_s;
    if (!ok) ++outliers_;
    return ok;
  }
  const double offset = now_s - capture_remote_s;
  recent_.push_back(offset);
  if (recent_.size() > kMedianSamples) recent_.pop_front();
  std::vector<double> sorted(recent_.begin(), recent_.end());
  const auto mid = sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2);
  std::nth_element(sorted.begin(), mid, sorted.end());
  const double median = *mid;
  // Samples the median has left behind (an outlier that came first, the clock before a step) go.
  std::erase_if(samples_, [&](const auto& s) { return std::abs(s.second - median) > kOutlierBound_s; });
  if (std::abs(offset - median) > kOutlierBound_s) {
    ++outliers_;
    return false;
  }
  // Monotonic deque of minima over the window: O(1) amortised.
  while (!samples_.empty() && samples_.back().second >= offset) samples_.pop_back();
  samples_.emplace_back(now_s, offset);
  while (samples_.size() > 1 && samples_.front().first < now_s - window_s_) samples_.pop_front();
  return true;
}

std::optional<double> ClockSync::offset_s() const {
  if (mode_ == Mode::shared) return 0.0;
  if (samples_.empty()) return std::nullopt;
  return samples_.front().second;
}

double ClockSync::to_local(double remote_s) const { return remote_s + offset_s().value_or(0.0); }

std::optional<double> CameraClocks::to_local(std::uint16_t camera, double capture_s, double now_s) {
  auto& clock = clocks_.try_emplace(camera, mode_).first->second;
  if (!clock.observe(capture_s, now_s)) return std::nullopt;
  return clock.to_local(capture_s);
}

}  // namespace jetswarm::bus

// The run loop's latency figures (capture -> wheel command, docs/PERFORMANCE.md).
#pragma once

#include <fmt/format.h>

#include <algorithm>
#include <cstddef>
#include <string>
#include <vector>

namespace jetswarm::fw {

/// Percentiles of a bounded number of latency samples (the newest 100000 kept), for the log.
class LatencyStats {
 public:
  void add(double s) {
    if (samples_.size() < kMax) {
      samples_.push_back(s);
    } else {
      samples_[next_++ % kMax] = s;
    }
  }
  std::string summary() {
    if (samples_.empty()) return "none";
    std::vector<double> v = samples_;
    std::sort(v.begin(), v.end());
    auto pct = [&](double p) {
      return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
    };
    return fmt::format("n={} p50={:.3f} ms p99={:.3f} ms max={:.3f} ms", v.size(), pct(0.5) * 1e3, pct(0.99) * 1e3,
                       v.back() * 1e3);
  }

 private:
  static constexpr std::size_t kMax = 100000;
  std::vector<double> samples_;
  std::size_t next_ = 0;
};

}  // namespace jetswarm::fw

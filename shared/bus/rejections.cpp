#include "jetswarm/bus/rejections.hpp"

#include <spdlog/spdlog.h>

#include <numeric>

namespace jetswarm::bus {

RejectionLog::RejectionLog(std::string owner, std::chrono::milliseconds log_period)
    : owner_(std::move(owner)), period_(log_period) {}

void RejectionLog::record(std::string_view topic, const DecodeError& error) {
  const auto i = static_cast<std::size_t>(error.reason);
  ++counts_[i];
  const auto now = std::chrono::steady_clock::now();
  if (counts_[i] > 1 && now - last_logged_[i] < period_) {
    ++suppressed_[i];
    return;
  }
  std::string shown(topic.substr(0, 64));
  for (char& c : shown)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  if (suppressed_[i] > 0) {
    spdlog::warn("{}: rejected '{}': {} ({} more {} rejections not logged; {} in total)", owner_, shown,
                 error.message(), suppressed_[i], to_string(error.reason), counts_[i]);
  } else {
    spdlog::warn("{}: rejected '{}': {} ({} in total)", owner_, shown, error.message(), counts_[i]);
  }
  suppressed_[i] = 0;
  last_logged_[i] = now;
}

std::uint64_t RejectionLog::total() const { return std::accumulate(counts_.begin(), counts_.end(), std::uint64_t{0}); }

}  // namespace jetswarm::bus

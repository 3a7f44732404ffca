#include "jetswarm/foxglove_live/flow.hpp"

#include <algorithm>

namespace jetswarm::foxglove_live {

Throttle::Throttle(std::size_t n_channels, double max_hz) : slots_(n_channels), interval_s_(1.0 / max_hz) {}

void Throttle::offer(Outgoing m) {
  if (m.channel >= slots_.size()) return;
  Slot& s = slots_[m.channel];
  if (s.pending) ++replaced_;
  s.pending = std::move(m);
}

std::vector<Outgoing> Throttle::due(double now_s) {
  std::vector<Outgoing> out;
  for (Slot& s : slots_) {
    // 1 us of slack: due at exactly next_due_s() despite the rounding of last + interval.
    if (!s.pending || (s.last_sent_s && now_s - *s.last_sent_s < interval_s_ - 1e-6)) continue;
    out.push_back(std::move(*s.pending));
    s.pending.reset();
    s.last_sent_s = now_s;
  }
  return out;
}

std::optional<double> Throttle::next_due_s() const {
  std::optional<double> next;
  for (const Slot& s : slots_) {
    if (!s.pending) continue;
    const double at = s.last_sent_s ? *s.last_sent_s + interval_s_ : 0.0;
    next = next ? std::min(*next, at) : at;
  }
  return next;
}

bool MessageBudget::take(double now_s) {
  if (last_s_) tokens_ = std::min(burst_, tokens_ + (now_s - *last_s_) * per_s_);
  last_s_ = now_s;
  if (tokens_ < 1.0) return false;
  tokens_ -= 1.0;
  return true;
}

bool LogLimit::allow(double now_s, std::uint64_t& held_back) {
  if (last_s_ && now_s - *last_s_ < period_s_) {
    ++held_;
    return false;
  }
  held_back = held_;
  held_ = 0;
  last_s_ = now_s;
  return true;
}

}  // namespace jetswarm::foxglove_live

#include "jetswarm/sim/stuck.hpp"

#include <map>

namespace jetswarm::sim {

std::vector<Metrics::StuckRobot> stuck_followers(const std::vector<Sample>& samples, const StuckParams& p) {
  struct Anchor {
    double since_s = 0.0;
    double error_m = 0.0;
    bool out = false;
  };
  std::map<int, Anchor> anchor;
  std::map<int, Metrics::StuckRobot> longest;
  for (const auto& s : samples) {
    for (const auto& f : s.followers) {
      Anchor& a = anchor[f.id];
      if (f.error_m <= p.out_of_place_m) {
        a.out = false;
        continue;
      }
      if (!a.out || f.error_m < a.error_m - p.progress_m) {
        a = {s.t_s, f.error_m, true};  // out of place from now, or closing in: the wait starts again
        continue;
      }
      const double length = s.t_s - a.since_s;
      auto& l = longest.try_emplace(f.id, Metrics::StuckRobot{f.id, 0.0, 0.0}).first->second;
      if (length > l.longest_s) l = {f.id, a.since_s, length};
    }
  }
  std::vector<Metrics::StuckRobot> out;
  for (const auto& [id, l] : longest)
    if (l.longest_s > p.stuck_after_s) out.push_back(l);
  return out;
}

}  // namespace jetswarm::sim

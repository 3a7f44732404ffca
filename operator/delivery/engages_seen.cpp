#include "jetswarm/delivery/engages_seen.hpp"

#include <algorithm>

namespace jetswarm::delivery {

std::vector<bus::EngageId> EngagesSeen::in_force() const {
  std::vector<bus::EngageId> ids = brokers_.active();
  for (const auto& [id, engages] : robots_) ids.insert(ids.end(), engages.begin(), engages.end());
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  if (ids.size() > bus::kMaxEstopReleases) ids.resize(bus::kMaxEstopReleases);
  return ids;
}

}  // namespace jetswarm::delivery

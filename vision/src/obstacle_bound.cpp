#include "jetswarm/vision/obstacle_bound.hpp"

#include <algorithm>
#include <tuple>

namespace jetswarm::vision {

std::size_t bound_obstacles(std::vector<bus::Circle>& circles) {
  if (circles.size() <= bus::kMaxObstacles) return 0;
  const std::size_t dropped = circles.size() - bus::kMaxObstacles;
  std::vector<bus::Circle> largest = circles;
  const auto bigger = [](const bus::Circle& a, const bus::Circle& b) {
    return std::tie(b.radius_m, a.x_m, a.y_m) < std::tie(a.radius_m, b.x_m, b.y_m);
  };
  std::nth_element(largest.begin(), largest.begin() + static_cast<std::ptrdiff_t>(bus::kMaxObstacles - 1),
                   largest.end(), bigger);
  const bus::Circle& last = largest[bus::kMaxObstacles - 1];  // the smallest kept
  std::vector<bus::Circle> kept;
  kept.reserve(bus::kMaxObstacles);
  for (const auto& c : circles)
    if (kept.size() < bus::kMaxObstacles && !bigger(last, c)) kept.push_back(c);
  circles = std::move(kept);
  return dropped;
}

}  // namespace jetswarm::vision

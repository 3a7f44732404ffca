// swarm-vision's obstacle lists stay within what robots accept (bus::kMaxObstacles): the largest are kept.
#include <doctest/doctest.h>

#include <algorithm>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/vision/obstacle_bound.hpp"

using namespace jetswarm;

TEST_CASE("a camera that sees 300 obstacles publishes the 256 largest, a list every robot accepts") {
  std::vector<bus::Circle> seen;
  for (int i = 0; i < 300; ++i) seen.push_back({0.1 * i, 1.0, 0.05 + 0.001 * ((i * 37) % 300)});
  std::vector<bus::Circle> kept = seen;
  CHECK(vision::bound_obstacles(kept) == 44);
  REQUIRE(kept.size() == bus::kMaxObstacles);
  double smallest_kept = 1e9;
  for (const auto& c : kept) smallest_kept = std::min(smallest_kept, c.radius_m);
  int larger_dropped = 0;
  for (const auto& c : seen) {
    const bool in = std::any_of(kept.begin(), kept.end(), [&](const bus::Circle& k) { return k.x_m == c.x_m; });
    larger_dropped += !in && c.radius_m > smallest_kept;
  }
  CHECK(larger_dropped == 0);
  bus::Obstacles o;
  o.circles = kept;
  CHECK(bus::decode<bus::Obstacles>(bus::encode(o)).ok());  // robots and the broker take it
  o.circles = seen;
  CHECK_FALSE(bus::decode<bus::Obstacles>(bus::encode(o)).ok());  // the whole list would have been refused
}

TEST_CASE("a list within the bound is left as it is") {
  std::vector<bus::Circle> seen(bus::kMaxObstacles, bus::Circle{1.0, 2.0, 0.1});
  CHECK(vision::bound_obstacles(seen) == 0);
  CHECK(seen.size() == bus::kMaxObstacles);
}

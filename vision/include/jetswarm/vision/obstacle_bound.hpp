// An obstacle list within what robots accept (bus::kMaxObstacles circles a list, docs/PROTOCOL.md): a camera
// that sees more keeps the largest and says how many it dropped. A longer list would be refused by every
// robot and the broker whole, leaving them on the camera's previous list.
#pragma once

#include <cstddef>
#include <vector>

#include "jetswarm/bus/messages.hpp"

namespace jetswarm::vision {

/// Keeps the bus::kMaxObstacles largest circles (by radius; ties by position), in their order; returns how
/// many were dropped (0: `circles` untouched).
std::size_t bound_obstacles(std::vector<bus::Circle>& circles);

}  // namespace jetswarm::vision

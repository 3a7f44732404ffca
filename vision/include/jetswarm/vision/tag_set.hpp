// How many robots a config's tag set can tell apart in one frame (`swarm-vision check` prints it).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "jetswarm/vision/config.hpp"

namespace jetswarm::vision {

struct TagSetCapacity {
  /// Colour tags: the colours a robot may wear (built in or [[colors]], but not the obstacles' colour).
  std::vector<std::string> colors;
  /// Robots with distinct identities: one per unordered pair of those colours (a pair and its reverse
  /// look the same turned 180 degrees, so they are one identity), or one per marker of the ArUco dictionary.
  std::size_t robots = 0;
};

TagSetCapacity tag_set_capacity(const VisionConfig& config);

/// One line for the operator: "tags: colour pairs from 6 colours (...): up to 15 robots told apart, 3 configured".
std::string describe_tag_set(const VisionConfig& config);

}  // namespace jetswarm::vision

#include "jetswarm/vision/tag_set.hpp"

#include <algorithm>
#include <opencv2/aruco.hpp>

#include "jetswarm/vision/pipeline.hpp"

namespace jetswarm::vision {

TagSetCapacity tag_set_capacity(const VisionConfig& config) {
  TagSetCapacity out;
  if (config.tags.kind == TagKind::aruco) {
    const int id = aruco_dictionary_id(config.tags.aruco_dictionary);
    const auto dict = cv::aruco::getPredefinedDictionary(id < 0 ? cv::aruco::DICT_4X4_50 : id);
    constexpr std::size_t kMaxArucoId = 1000;  // [[robots]] aruco_id is 0..999
    out.robots = std::min(static_cast<std::size_t>(dict->bytesList.rows), kMaxArucoId);
    return out;
  }
  out.colors = builtin_color_names();
  for (const auto& [name, c] : config.colors)
    if (std::find(out.colors.begin(), out.colors.end(), name) == out.colors.end()) out.colors.push_back(name);
  std::erase(out.colors, config.obstacles.color);
  const std::size_t k = out.colors.size();
  out.robots = k * (k - std::min<std::size_t>(k, 1)) / 2;
  return out;
}

std::string describe_tag_set(const VisionConfig& config) {
  const TagSetCapacity cap = tag_set_capacity(config);
  const std::string configured = std::to_string(config.robots.size()) + " configured";
  if (config.tags.kind == TagKind::aruco)
    return "tags: ArUco " + config.tags.aruco_dictionary + ": up to " + std::to_string(cap.robots) +
           " robots told apart, " + configured;
  std::string names;
  for (const auto& c : cap.colors) names += (names.empty() ? "" : ", ") + c;
  return "tags: colour pairs from " + std::to_string(cap.colors.size()) + " colours (" + names + "): up to " +
         std::to_string(cap.robots) + " robots told apart (a pair and its reverse are one), " + configured;
}

}  // namespace jetswarm::vision

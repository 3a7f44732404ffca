// How much of a colour tag the camera sees, for the quality of a pose (docs/VISION.md, "Quality"). A tag
// partly behind an obstacle keeps a blob, but a smaller one of another shape, and its centroid moves
// toward the visible part: the pose is off while the binary blob's area alone may even look better.
#pragma once

#include <array>
#include <opencv2/core.hpp>

namespace jetswarm::vision {

/// What a tag's chroma weights (linear in how much of each pixel the tag covers) say about the blob.
struct TagMoments {
  double covered_px =
      0.0;  // pixels the tag covers: the weights' sum over a fully covered pixel's weight; 0: unmeasured
  cv::Point2d centroid_px;  // weighted centroid (the coordinates the weights were added at)
  cv::Vec3d spread_px2;     // weighted second central moments xx, xy, yy
};

/// Sums of integer chroma weights (0..255) at pixel coordinates relative to `origin`.
struct MomentSums {
  cv::Point2d origin;
  double w = 0.0, x = 0.0, y = 0.0, xx = 0.0, xy = 0.0, yy = 0.0;
  std::array<int, 256> count{};  // pixels per weight
  void add(int weight, int px, int py) {
    const double fw = weight;
    w += fw;
    x += fw * px;
    y += fw * py;
    xx += fw * px * px;
    xy += fw * px * py;
    yy += fw * py * py;
    ++count[static_cast<std::size_t>(weight)];
  }
  /// `mask_px`: the binary blob's pixel count. A fully covered pixel's weight is the mean of the
  /// largest quarter of mask_px weights (most of a blob's pixels are inside the tag; the quarter keeps
  /// the fringe out and averages the noise).
  TagMoments moments(int mask_px) const;
};

/// Blur spreads a tag's edge into pixels whose chroma is below the weights' floor: a whole tag under
/// blur sigma 0.8 px measures about 0.93 of its area. Its robot's other tag, under the same blur and
/// light, is the reference; a reference below 1 - kBlurAllowance counts as a hidden tag, not blur.
inline constexpr double kBlurAllowance = 0.15;

/// The covered area against the disc of radius `tag_radius_m` seen through `px_per_m` (the image's
/// Jacobian at the tag, at tag height, pixels per metre); 1 when not measured.
double covered_ratio(const TagMoments& m, const cv::Matx22d& px_per_m, double tag_radius_m);

/// The share of a tag hidden, 0..1: the larger of what its covered area lacks against `whole_ratio`
/// (the covered ratio of a whole tag here: the larger of its robot's two) and what its shape lacks.
/// The shape term is the share a straight cut (an obstacle's edge) takes off a disc to leave the
/// blob's ratio of principal spreads (each against the disc's): a cut thins the blob across it far
/// more than along it, whatever the blur.
double hidden_share(const TagMoments& m, const cv::Matx22d& px_per_m, double tag_radius_m, double whole_ratio);

}  // namespace jetswarm::vision

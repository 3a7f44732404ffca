#include "tag_visibility.hpp"

#include <algorithm>
#include <cmath>

#include "jetswarm/geometry.hpp"

namespace jetswarm::vision {

TagMoments MomentSums::moments(int mask_px) const {
  TagMoments m;
  if (w <= 0.0) return m;
  // The mean of the largest `want` weights, from the top of the histogram down.
  const int want = std::max(1, mask_px / 4);
  int taken = 0;
  double top = 0.0;
  for (int v = 255; v > 0 && taken < want; --v) {
    const int n = std::min(count[static_cast<std::size_t>(v)], want - taken);
    taken += n;
    top += static_cast<double>(n) * v;
  }
  const double full = taken > 0 ? top / taken : 0.0;
  const cv::Point2d c(x / w, y / w);
  m.centroid_px = origin + c;
  m.spread_px2 = {xx / w - c.x * c.x, xy / w - c.x * c.y, yy / w - c.y * c.y};
  m.covered_px = full > 0.0 ? w / full : 0.0;
  return m;
}

namespace {

// A disc cut by a straight edge (an obstacle's silhouette is nearly straight across a 5 cm tag): the
// square root of its two principal second moments' ratio against the share cut off, integrated
// numerically. Interpolated linearly between the rows.
constexpr double kCut[][2] = {{1.0, 0.0},    {0.9205, 0.05}, {0.8577, 0.1}, {0.8034, 0.15}, {0.755, 0.2},
                              {0.6707, 0.3}, {0.5966, 0.4},  {0.5287, 0.5}, {0.464, 0.6},   {0.3994, 0.7},
                              {0.3306, 0.8}, {0.2478, 0.9},  {0.0, 1.0}};

double cut_share(double spread_ratio_sqrt) {
  const double r = std::clamp(spread_ratio_sqrt, 0.0, 1.0);
  for (std::size_t i = 1; i < std::size(kCut); ++i)
    if (r >= kCut[i][0]) {
      const double t = (kCut[i - 1][0] - r) / (kCut[i - 1][0] - kCut[i][0]);
      return kCut[i - 1][1] + t * (kCut[i][1] - kCut[i - 1][1]);
    }
  return 1.0;
}

}  // namespace

double covered_ratio(const TagMoments& m, const cv::Matx22d& px_per_m, double tag_radius_m) {
  if (m.covered_px <= 0.0) return 1.0;  // not measured (the reduced whole-frame pass)
  const double expected_px = kPi * tag_radius_m * tag_radius_m * std::abs(cv::determinant(px_per_m));
  return expected_px > 0.0 ? m.covered_px / expected_px : 0.0;
}

double hidden_share(const TagMoments& m, const cv::Matx22d& px_per_m, double tag_radius_m, double whole_ratio) {
  if (m.covered_px <= 0.0) return 0.0;
  const double r2 = tag_radius_m * tag_radius_m;
  const double ref = std::clamp(whole_ratio, 1.0 - kBlurAllowance, 1.0);
  const double by_area = 1.0 - std::min(1.0, covered_ratio(m, px_per_m, tag_radius_m) / ref);
  // A disc's second moments are r^2/4 I; seen through J they are r^2/4 J J^T. The eigenvalues of
  // expected^-1 * observed are the blob's principal spreads against the disc's.
  const cv::Matx22d expected = 0.25 * r2 * px_per_m * px_per_m.t();
  const cv::Matx22d seen(m.spread_px2[0], m.spread_px2[1], m.spread_px2[1], m.spread_px2[2]);
  const cv::Matx22d a = expected.inv() * seen;
  const double half_trace = 0.5 * (a(0, 0) + a(1, 1));
  const double root = std::sqrt(std::max(0.0, half_trace * half_trace - cv::determinant(a)));
  const double hi = half_trace + root, lo = half_trace - root;
  const double by_shape = hi > 0.0 ? cut_share(std::sqrt(std::max(0.0, lo / hi))) : 1.0;
  return std::max(by_area, by_shape);
}

}  // namespace jetswarm::vision

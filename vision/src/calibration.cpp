#include "jetswarm/vision/calibration.hpp"

#include <cmath>
#include <cstdio>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "jetswarm/vision/pipeline.hpp"

namespace jetswarm::vision {

std::optional<cv::Size> parse_board_size(const std::string& text) {
  int cols = 0;
  int rows = 0;
  char x = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &cols, &x, &rows, &extra) != 3 || (x != 'x' && x != 'X'))
    return std::nullopt;
  if (cols < 2 || rows < 2) return std::nullopt;
  return cv::Size(cols, rows);
}

std::optional<std::vector<cv::Point2f>> find_chessboard(const cv::Mat& image, cv::Size inner_corners) {
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else
    grey = image;
  std::vector<cv::Point2f> corners;
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_FAST_CHECK | cv::CALIB_CB_NORMALIZE_IMAGE;
  if (!cv::findChessboardCorners(grey, inner_corners, corners, flags)) return std::nullopt;
  // The sample's refinement: 11x11 window, 30 iterations or 0.0001 px.
  cv::cornerSubPix(grey, corners, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.0001));
  return corners;
}

Result<IntrinsicsResult> calibrate_intrinsics(const std::vector<std::vector<cv::Point2f>>& views,
                                              const ChessboardSpec& board, cv::Size image_size) {
  using R = Result<IntrinsicsResult>;
  if (views.size() < 3)
    return R::failure("intrinsics: need at least 3 views with the whole board, got " + std::to_string(views.size()));
  if (board.square_m <= 0) return R::failure("intrinsics: square size must be > 0");
  std::vector<cv::Point3f> model;
  for (int j = 0; j < board.inner_corners.height; ++j)
    for (int i = 0; i < board.inner_corners.width; ++i)
      model.emplace_back(static_cast<float>(i * board.square_m), static_cast<float>(j * board.square_m), 0.0f);
  const std::vector<std::vector<cv::Point3f>> object(views.size(), model);
  for (const auto& v : views)
    if (v.size() != model.size())
      return R::failure("intrinsics: a view has " + std::to_string(v.size()) + " corners, the board " +
                        std::to_string(model.size()));

  cv::Mat k = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat d = cv::Mat::zeros(5, 1, CV_64F);
  std::vector<cv::Mat> rvecs;
  std::vector<cv::Mat> tvecs;
  try {
    cv::calibrateCamera(object, views, image_size, k, d, rvecs, tvecs, cv::CALIB_FIX_K4 | cv::CALIB_FIX_K5);
  } catch (const cv::Exception& e) {
    return R::failure(std::string("intrinsics: calibrateCamera failed: ") + e.what());
  }
  IntrinsicsResult out;
  out.camera.camera_matrix = cv::Matx33d(k.ptr<double>());
  out.camera.distortion.assign(d.ptr<double>(), d.ptr<double>() + d.total());
  out.camera.image_size = image_size;
  // The sample's figure: RMS over every corner of every view.
  double total2 = 0.0;
  std::size_t points = 0;
  std::set<int> cells;
  for (std::size_t v = 0; v < views.size(); ++v) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object[v], rvecs[v], tvecs[v], k, d, projected);
    double e2 = 0.0;
    for (std::size_t i = 0; i < projected.size(); ++i) {
      const double e = cv::norm(projected[i] - views[v][i]);
      e2 += e * e;
      const int cx = std::clamp(static_cast<int>(6.0 * static_cast<double>(views[v][i].x) / image_size.width), 0, 5);
      const int cy = std::clamp(static_cast<int>(6.0 * static_cast<double>(views[v][i].y) / image_size.height), 0, 5);
      cells.insert(cy * 6 + cx);
    }
    out.per_view_error_px.push_back(std::sqrt(e2 / static_cast<double>(projected.size())));
    total2 += e2;
    points += projected.size();
  }
  out.camera.avg_reprojection_error_px = std::sqrt(total2 / static_cast<double>(points));
  out.coverage = static_cast<double>(cells.size()) / 36.0;
  char buf[200];
  if (out.camera.avg_reprojection_error_px > 0.5) {
    std::snprintf(buf, sizeof buf,
                  "reprojection error %.2f px is poor (good: below 0.5 px): blurred or moving views, or a bent board",
                  out.camera.avg_reprojection_error_px);
    out.warnings.emplace_back(buf);
  }
  if (out.coverage < 0.75) {
    std::snprintf(buf, sizeof buf,
                  "the views cover only %.0f %% of the image: add views with the board near the edges and corners "
                  "(distortion is strongest there)",
                  100.0 * out.coverage);
    out.warnings.emplace_back(buf);
  }
  if (views.size() < 10)
    out.warnings.emplace_back("fewer than 10 views: 15-25 at varied tilts give a stable calibration");
  return out;
}

Result<std::vector<FloorCorrespondence>> aruco_floor_points(const cv::Mat& image,
                                                            const std::vector<FloorMarker>& markers, double size_m,
                                                            const std::string& dictionary) {
  using R = Result<std::vector<FloorCorrespondence>>;
  const int dict_id = aruco_dictionary_id(dictionary);
  if (dict_id < 0) return R::failure("unknown ArUco dictionary '" + dictionary + "' (e.g. DICT_4X4_50)");
  const auto dict = cv::aruco::getPredefinedDictionary(dict_id);
  auto params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  std::vector<int> ids;
  std::vector<std::vector<cv::Point2f>> corners;
  cv::aruco::detectMarkers(image, dict, corners, ids, params);
  std::vector<FloorCorrespondence> out;
  const double h = 0.5 * size_m;
  for (std::size_t k = 0; k < ids.size(); ++k) {
    for (const auto& m : markers) {
      if (m.id != ids[k]) continue;
      // Corners as OpenCV returns them: top-left, top-right, bottom-right, bottom-left.
      const Vec2 offsets[4] = {{-h, h}, {h, h}, {h, -h}, {-h, -h}};
      for (int c = 0; c < 4; ++c)
        out.push_back({m.centre_m + offsets[c], 0.0, cv::Point2d(corners[k][static_cast<std::size_t>(c)])});
    }
  }
  if (out.empty()) return R::failure("none of the listed ArUco markers was found in the image");
  return out;
}

}  // namespace jetswarm::vision

// Camera intrinsics from chessboard views, done the way OpenCV's calibration sample does it (same
// corner refinement, flags and error figure), plus the checks that tell a user a calibration is poor.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/vision/camera.hpp"

namespace jetswarm::vision {

struct ChessboardSpec {
  cv::Size inner_corners;  // columns x rows of inner corners, as OpenCV counts them
  double square_m = 0.0;
};

/// Parses "COLSxROWS" (e.g. "9x6"); nullopt when malformed or below 2x2.
std::optional<cv::Size> parse_board_size(const std::string& text);

/// Inner corners of the board in an image (refined to sub-pixel), or nullopt when not all are found.
std::optional<std::vector<cv::Point2f>> find_chessboard(const cv::Mat& image, cv::Size inner_corners);

struct IntrinsicsResult {
  CameraModel camera;  // avg_reprojection_error_px filled in
  std::vector<double> per_view_error_px;
  double coverage = 0.0;              // fraction of a 6x6 grid of image cells that some corner falls in
  std::vector<std::string> warnings;  // poor error, poor coverage, too few views
};

/// Calibrates from the corners of several views (at least 3). Flags: CALIB_FIX_K4 | CALIB_FIX_K5
/// (k1 k2 p1 p2 k3), as OpenCV's sample.
Result<IntrinsicsResult> calibrate_intrinsics(const std::vector<std::vector<cv::Point2f>>& views,
                                              const ChessboardSpec& board, cv::Size image_size);

/// An ArUco marker laid flat on the floor: its centre, with the marker's x axis (left to right as
/// printed) along the floor's +x and its top edge toward +y.
struct FloorMarker {
  int id = 0;
  Vec2 centre_m;
};

/// Floor correspondences (four corners per marker) from the markers found in `image`; markers not
/// in `markers` are ignored. An error when fewer than one listed marker is found or the dictionary is unknown.
Result<std::vector<FloorCorrespondence>> aruco_floor_points(const cv::Mat& image,
                                                            const std::vector<FloorMarker>& markers, double size_m,
                                                            const std::string& dictionary);

}  // namespace jetswarm::vision

// The camera model (OpenCV's pinhole + distortion), the floor frame (the floor's pose in the camera),
// and the mapping between pixels and points on horizontal planes above the floor.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "jetswarm/geometry.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::vision {

/// Intrinsics as OpenCV's calibration writes them: pinhole camera matrix and distortion
/// coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]).
struct CameraModel {
  cv::Matx33d camera_matrix = cv::Matx33d::eye();
  std::vector<double> distortion;  // 0, 4, 5, 8, 12 or 14 coefficients
  cv::Size image_size;
  double avg_reprojection_error_px = 0.0;  // from calibration; 0 when unknown

  /// The same camera at another resolution (same field of view): scales fx, fy, cx, cy.
  CameraModel scaled_to(cv::Size size) const;
};

/// Reads an OpenCV FileStorage file with the key names of OpenCV's calibration sample
/// (camera_matrix, distortion_coefficients, image_width, image_height, avg_reprojection_error).
Result<CameraModel> load_camera_model(const std::string& path);
/// Writes the same keys (plus calibration_time), readable by OpenCV's own tools.
Result<> save_camera_model(const CameraModel& camera, const std::string& path);

/// The floor's pose in the camera frame: p_camera = R(rvec) p_floor + tvec. The floor frame has x, y
/// on the floor and z up, in metres.
struct FloorFrame {
  cv::Vec3d rvec_floor_to_camera{0.0, 0.0, 0.0};
  cv::Vec3d tvec_floor_to_camera_m{0.0, 0.0, 1.0};
  double reprojection_error_px = 0.0;  // RMS over the points it was estimated from; 0 when unknown

  /// A camera at (x_m, y_m, height_m) looking straight down, image right along floor +x, image down
  /// along floor -y (so the floor's axes read as on a map), then tilted by tilt_x/tilt_y radians
  /// about the camera's own x and y axes. For tests, the simulator and a first guess.
  static FloorFrame looking_down(double x_m, double y_m, double height_m, double tilt_x_rad = 0.0,
                                 double tilt_y_rad = 0.0);
};

/// Reads/writes floor_rvec, floor_tvec and floor_reprojection_error (OpenCV FileStorage).
Result<FloorFrame> load_floor_frame(const std::string& path);
Result<> save_floor_frame(const FloorFrame& floor, const std::string& path);

/// Pixel <-> floor through the calibration: undistorts points (never whole frames) and intersects
/// the viewing ray with the horizontal plane z = height_m, so a tag on top of a robot is placed
/// where the robot is, not where parallax puts it.
class FloorMapper {
 public:
  FloorMapper(CameraModel camera, FloorFrame floor);

  /// The point at height_m above the floor seen at `pixel` (distorted image coordinates), or
  /// nullopt when the ray does not reach that plane in front of the camera.
  std::optional<Vec2> to_floor(cv::Point2d pixel, double height_m) const;
  /// Many pixels at once (one undistortion call); entries are nullopt where to_floor would be.
  std::vector<std::optional<Vec2>> to_floor(std::span<const cv::Point2d> pixels, double height_m) const;
  /// The (distorted) pixel where the floor point (x, y, height) appears.
  cv::Point2d to_pixel(const Vec2& p_floor_m, double height_m) const;
  std::vector<cv::Point2d> to_pixels(std::span<const cv::Point3d> p_floor_m) const;
  /// The point at height_m on the ray through normalised (undistorted) camera coordinates `n`
  /// (undistort_to_normalised): one undistortion for several planes.
  std::optional<Vec2> intersect(cv::Point2d normalised, double height_m) const;
  /// Image scale at a floor point: pixels per metre on the plane at height_m (for window sizes).
  double pixels_per_metre(const Vec2& p_floor_m, double height_m) const;

  const CameraModel& camera() const { return camera_; }
  const FloorFrame& floor() const { return floor_; }
  /// Where the camera's optical centre is, in the floor frame (z is its height above the floor).
  cv::Vec3d camera_centre_m() const { return camera_centre_floor_m_; }

 private:
  CameraModel camera_;
  FloorFrame floor_;
  cv::Matx33d r_floor_from_camera_;  // R^T
  cv::Vec3d camera_centre_floor_m_;  // -R^T t
};

/// Undistorts to normalised camera coordinates with a tight stopping rule (OpenCV's default stops
/// after 5 iterations, which leaves tenths of a pixel at the corners of a wide lens).
void undistort_to_normalised(std::span<const cv::Point2d> pixels, const CameraModel& camera,
                             std::vector<cv::Point2d>& normalised);

/// One floor point with known coordinates and where it is seen in the image.
struct FloorCorrespondence {
  Vec2 p_floor_m;
  double height_m = 0.0;
  cv::Point2d pixel;
};

struct FloorEstimate {
  FloorFrame floor;
  double rms_reprojection_px = 0.0;
  double max_floor_error_m = 0.0;  // the points mapped back to the floor vs their known coordinates
};

/// The camera's pose relative to the floor from at least four known floor points (solvePnP,
/// planar IPPE start then Levenberg-Marquardt refinement).
Result<FloorEstimate> estimate_floor_frame(const CameraModel& camera, std::span<const FloorCorrespondence> points);

}  // namespace jetswarm::vision

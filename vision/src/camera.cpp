#include "jetswarm/vision/camera.hpp"

#include <cmath>
#include <ctime>
#include <filesystem>
#include <opencv2/calib3d.hpp>

namespace jetswarm::vision {

CameraModel CameraModel::scaled_to(cv::Size size) const {
  CameraModel out = *this;
  const double sx = static_cast<double>(size.width) / image_size.width;
  const double sy = static_cast<double>(size.height) / image_size.height;
  out.camera_matrix(0, 0) *= sx;
  out.camera_matrix(0, 2) = (camera_matrix(0, 2) + 0.5) * sx - 0.5;  // pixel centres, not corners, scale
  out.camera_matrix(1, 1) *= sy;
  out.camera_matrix(1, 2) = (camera_matrix(1, 2) + 0.5) * sy - 0.5;
  out.image_size = size;
  return out;
}

namespace {

bool valid_distortion_count(std::size_t n) { return n == 0 || n == 4 || n == 5 || n == 8 || n == 12 || n == 14; }

// OpenCV throws on a file it cannot parse; the error names the file either way.
Result<> open_for_reading(cv::FileStorage& fs, const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) return Result<>::failure(path + ": no such file");
  try {
    if (!fs.open(path, cv::FileStorage::READ)) return Result<>::failure(path + ": cannot open");
  } catch (const cv::Exception& e) {
    return Result<>::failure(path + ": not an OpenCV FileStorage file: " + e.what());
  }
  return {};
}

Result<> open_for_writing(cv::FileStorage& fs, const std::string& path) {
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) return Result<>::failure(path + ": cannot write");
  } catch (const cv::Exception& e) {
    return Result<>::failure(path + ": " + e.what());
  }
  return {};
}

}  // namespace

Result<CameraModel> load_camera_model(const std::string& path) {
  cv::FileStorage fs;
  if (auto opened = open_for_reading(fs, path); !opened) return Result<CameraModel>::failure(opened.error());
  CameraModel cam;
  cv::Mat k;
  cv::Mat d;
  fs["camera_matrix"] >> k;
  fs["distortion_coefficients"] >> d;
  if (k.empty() || k.rows != 3 || k.cols != 3)
    return Result<CameraModel>::failure(path + ": camera_matrix: missing or not 3x3");
  k.convertTo(k, CV_64F);
  cam.camera_matrix = cv::Matx33d(k.ptr<double>());
  if (!d.empty()) {
    d.convertTo(d, CV_64F);
    d = d.reshape(1, 1);
    cam.distortion.assign(d.ptr<double>(), d.ptr<double>() + d.cols);
  }
  if (!valid_distortion_count(cam.distortion.size()))
    return Result<CameraModel>::failure(path + ": distortion_coefficients: " + std::to_string(cam.distortion.size()) +
                                        " coefficients (OpenCV uses 4, 5, 8, 12 or 14)");
  int w = 0;
  int h = 0;
  fs["image_width"] >> w;
  fs["image_height"] >> h;
  if (w <= 0 || h <= 0) return Result<CameraModel>::failure(path + ": image_width/image_height: missing or not > 0");
  cam.image_size = {w, h};
  if (!fs["avg_reprojection_error"].empty()) fs["avg_reprojection_error"] >> cam.avg_reprojection_error_px;
  if (cam.camera_matrix(0, 0) <= 0 || cam.camera_matrix(1, 1) <= 0)
    return Result<CameraModel>::failure(path + ": camera_matrix: focal lengths must be > 0");
  return cam;
}

Result<> save_camera_model(const CameraModel& camera, const std::string& path) {
  cv::FileStorage fs;
  if (auto opened = open_for_writing(fs, path); !opened) return opened;
  const std::time_t now = std::time(nullptr);
  char stamp[64];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%d %H:%M:%S", std::localtime(&now));
  fs << "calibration_time" << stamp;
  fs << "image_width" << camera.image_size.width;
  fs << "image_height" << camera.image_size.height;
  fs << "camera_matrix" << cv::Mat(camera.camera_matrix);
  fs << "distortion_coefficients" << cv::Mat(camera.distortion, true).reshape(1, 1).t();
  fs << "avg_reprojection_error" << camera.avg_reprojection_error_px;
  return {};
}

FloorFrame FloorFrame::looking_down(double x_m, double y_m, double height_m, double tilt_x_rad, double tilt_y_rad) {
  // Camera axes in the floor frame: x right = floor +x, y down = floor -y, z forward = floor -z.
  const cv::Matx33d r_down(1, 0, 0, 0, -1, 0, 0, 0, -1);
  cv::Matx33d tilt_x;
  cv::Matx33d tilt_y;
  cv::Rodrigues(cv::Vec3d(tilt_x_rad, 0, 0), tilt_x);
  cv::Rodrigues(cv::Vec3d(0, tilt_y_rad, 0), tilt_y);
  const cv::Matx33d r = tilt_y * tilt_x * r_down;
  const cv::Vec3d centre(x_m, y_m, height_m);
  FloorFrame f;
  cv::Rodrigues(r, f.rvec_floor_to_camera);
  f.tvec_floor_to_camera_m = -(r * centre);
  return f;
}

Result<FloorFrame> load_floor_frame(const std::string& path) {
  cv::FileStorage fs;
  if (auto opened = open_for_reading(fs, path); !opened) return Result<FloorFrame>::failure(opened.error());
  cv::Mat r;
  cv::Mat t;
  fs["floor_rvec"] >> r;
  fs["floor_tvec"] >> t;
  if (r.total() != 3) return Result<FloorFrame>::failure(path + ": floor_rvec: missing or not 3 numbers");
  if (t.total() != 3) return Result<FloorFrame>::failure(path + ": floor_tvec: missing or not 3 numbers");
  r.convertTo(r, CV_64F);
  t.convertTo(t, CV_64F);
  FloorFrame f;
  f.rvec_floor_to_camera = cv::Vec3d(r.ptr<double>());
  f.tvec_floor_to_camera_m = cv::Vec3d(t.ptr<double>());
  if (!fs["floor_reprojection_error"].empty()) fs["floor_reprojection_error"] >> f.reprojection_error_px;
  return f;
}

Result<> save_floor_frame(const FloorFrame& floor, const std::string& path) {
  cv::FileStorage fs;
  if (auto opened = open_for_writing(fs, path); !opened) return opened;
  fs.writeComment("The floor's pose in the camera: p_camera = R(floor_rvec) p_floor + floor_tvec (metres)");
  fs << "floor_rvec" << cv::Mat(floor.rvec_floor_to_camera);
  fs << "floor_tvec" << cv::Mat(floor.tvec_floor_to_camera_m);
  fs << "floor_reprojection_error" << floor.reprojection_error_px;
  return {};
}

void undistort_to_normalised(std::span<const cv::Point2d> pixels, const CameraModel& camera,
                             std::vector<cv::Point2d>& normalised) {
  normalised.resize(pixels.size());
  if (pixels.empty()) return;
  const cv::Mat src(static_cast<int>(pixels.size()), 1, CV_64FC2, const_cast<cv::Point2d*>(pixels.data()));
  cv::Mat dst(static_cast<int>(pixels.size()), 1, CV_64FC2, normalised.data());
  cv::undistortPoints(src, dst, camera.camera_matrix, camera.distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
}

FloorMapper::FloorMapper(CameraModel camera, FloorFrame floor) : camera_(std::move(camera)), floor_(floor) {
  cv::Matx33d r;
  cv::Rodrigues(floor_.rvec_floor_to_camera, r);
  r_floor_from_camera_ = r.t();
  camera_centre_floor_m_ = -(r_floor_from_camera_ * floor_.tvec_floor_to_camera_m);
}

std::optional<Vec2> FloorMapper::intersect(cv::Point2d n, double height_m) const {
  const cv::Vec3d dir = r_floor_from_camera_ * cv::Vec3d(n.x, n.y, 1.0);
  if (std::abs(dir[2]) < 1e-12) return std::nullopt;
  const double s = (height_m - camera_centre_floor_m_[2]) / dir[2];
  if (s <= 0.0) return std::nullopt;
  return Vec2(camera_centre_floor_m_[0] + s * dir[0], camera_centre_floor_m_[1] + s * dir[1]);
}

std::optional<Vec2> FloorMapper::to_floor(cv::Point2d pixel, double height_m) const {
  std::vector<cv::Point2d> n;
  undistort_to_normalised(std::span(&pixel, 1), camera_, n);
  return intersect(n[0], height_m);
}

std::vector<std::optional<Vec2>> FloorMapper::to_floor(std::span<const cv::Point2d> pixels, double height_m) const {
  std::vector<cv::Point2d> n;
  undistort_to_normalised(pixels, camera_, n);
  std::vector<std::optional<Vec2>> out;
  out.reserve(n.size());
  for (const auto& p : n) out.push_back(intersect(p, height_m));
  return out;
}

cv::Point2d FloorMapper::to_pixel(const Vec2& p_floor_m, double height_m) const {
  const cv::Point3d p(p_floor_m.x(), p_floor_m.y(), height_m);
  return to_pixels(std::span(&p, 1))[0];
}

std::vector<cv::Point2d> FloorMapper::to_pixels(std::span<const cv::Point3d> p_floor_m) const {
  std::vector<cv::Point2d> out;
  if (p_floor_m.empty()) return out;
  const cv::Mat src(static_cast<int>(p_floor_m.size()), 1, CV_64FC3, const_cast<cv::Point3d*>(p_floor_m.data()));
  cv::projectPoints(src, floor_.rvec_floor_to_camera, floor_.tvec_floor_to_camera_m, camera_.camera_matrix,
                    camera_.distortion, out);
  return out;
}

double FloorMapper::pixels_per_metre(const Vec2& p_floor_m, double height_m) const {
  const double step_m = 0.01;
  const cv::Point3d pts[3] = {{p_floor_m.x(), p_floor_m.y(), height_m},
                              {p_floor_m.x() + step_m, p_floor_m.y(), height_m},
                              {p_floor_m.x(), p_floor_m.y() + step_m, height_m}};
  const auto px = to_pixels(pts);
  return 0.5 * (cv::norm(px[1] - px[0]) + cv::norm(px[2] - px[0])) / step_m;
}

Result<FloorEstimate> estimate_floor_frame(const CameraModel& camera, std::span<const FloorCorrespondence> points) {
  if (points.size() < 4)
    return Result<FloorEstimate>::failure("floor frame: need at least 4 points with known floor coordinates, got " +
                                          std::to_string(points.size()));
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  bool planar = true;
  for (const auto& p : points) {
    object.emplace_back(p.p_floor_m.x(), p.p_floor_m.y(), p.height_m);
    image.push_back(p.pixel);
    planar = planar && std::abs(p.height_m - points[0].height_m) < 1e-9;
  }
  cv::Vec3d rvec;
  cv::Vec3d tvec;
  bool ok = false;
  try {
    ok = cv::solvePnP(object, image, camera.camera_matrix, camera.distortion, rvec, tvec, false,
                      planar && points[0].height_m == 0.0 ? cv::SOLVEPNP_IPPE : cv::SOLVEPNP_ITERATIVE);
    if (ok)
      cv::solvePnPRefineLM(object, image, camera.camera_matrix, camera.distortion, rvec, tvec,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  } catch (const cv::Exception& e) {
    return Result<FloorEstimate>::failure(std::string("floor frame: solvePnP failed: ") + e.what());
  }
  if (!ok) return Result<FloorEstimate>::failure("floor frame: solvePnP found no pose (points collinear?)");
  FloorEstimate est;
  est.floor.rvec_floor_to_camera = rvec;
  est.floor.tvec_floor_to_camera_m = tvec;
  std::vector<cv::Point2d> reprojected;
  cv::projectPoints(object, rvec, tvec, camera.camera_matrix, camera.distortion, reprojected);
  double sum2 = 0.0;
  for (std::size_t i = 0; i < image.size(); ++i) {
    const double e = cv::norm(reprojected[i] - image[i]);
    sum2 += e * e;
  }
  est.rms_reprojection_px = std::sqrt(sum2 / static_cast<double>(image.size()));
  est.floor.reprojection_error_px = est.rms_reprojection_px;
  const FloorMapper mapper(camera, est.floor);
  for (const auto& p : points) {
    const auto back = mapper.to_floor(p.pixel, p.height_m);
    if (!back) return Result<FloorEstimate>::failure("floor frame: a point maps behind the camera");
    est.max_floor_error_m = std::max(est.max_floor_error_m, (*back - p.p_floor_m).norm());
  }
  // A camera below the floor means the points were mirrored (x and y swapped, or a left-handed frame).
  if (mapper.camera_centre_m()[2] <= 0.0)
    return Result<FloorEstimate>::failure(
        "floor frame: the camera comes out below the floor: are the floor points mirrored (x and y swapped)?");
  return est;
}

}  // namespace jetswarm::vision

// Floor mapping, floor-frame estimation, calibration files, and intrinsics from rendered chessboards.
#include <doctest/doctest.h>

#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <random>

#include "jetswarm/vision/calibration.hpp"
#include "jetswarm/vision/render.hpp"
#include "scene.hpp"

using namespace jetswarm;
using namespace jetswarm::vision;

namespace {

std::string temp_path(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("jetswarm-vision-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

}  // namespace

TEST_CASE("pixel to floor inverts floor to pixel at every height, distortion included") {
  const FloorMapper mapper(test::camera_720p(), test::floor_frame());
  double worst_m = 0.0;
  for (const double h : {0.0, 0.10, 0.25})
    for (double x = 0.0; x <= test::kArenaW_m; x += 0.25)
      for (double y = 0.0; y <= test::kArenaH_m; y += 0.25) {
        const auto back = mapper.to_floor(mapper.to_pixel(Vec2(x, y), h), h);
        REQUIRE(back);
        worst_m = std::max(worst_m, (*back - Vec2(x, y)).norm());
      }
  CHECK(worst_m < 1e-6);  // the inverse is exact; 2 mm is the budget for the estimated floor frame below
}

TEST_CASE("the floor frame from six marked floor points puts other floor points back within 2 mm") {
  const auto camera = test::camera_720p();
  const FloorMapper truth(camera, test::floor_frame());
  // Marks at the arena's corners and two mid-sides, clicked with 0.3 px error.
  std::mt19937 rng(3);
  std::normal_distribution<double> click(0.0, 0.3);
  std::vector<FloorCorrespondence> marks;
  for (const auto& p : {Vec2(0, 0), Vec2(2.5, 0), Vec2(2.5, 2), Vec2(0, 2), Vec2(1.25, 0), Vec2(1.25, 2)}) {
    const auto px = truth.to_pixel(p, 0.0);
    marks.push_back({p, 0.0, {px.x + click(rng), px.y + click(rng)}});
  }
  const auto est = estimate_floor_frame(camera, marks);
  REQUIRE_MESSAGE(est, (est ? "" : est.error().message));
  CHECK(est->rms_reprojection_px < 1.0);
  const FloorMapper mapper(camera, est->floor);
  double worst_m = 0.0;
  for (const double h : {0.0, 0.10})
    for (double x = 0.1; x <= 2.4; x += 0.2)
      for (double y = 0.1; y <= 1.9; y += 0.2) {
        const auto got = mapper.to_floor(truth.to_pixel(Vec2(x, y), h), h);
        REQUIRE(got);
        worst_m = std::max(worst_m, (*got - Vec2(x, y)).norm());
      }
  MESSAGE("worst floor error " << worst_m * 1000.0 << " mm");
  CHECK(worst_m < 0.002);
}

TEST_CASE("floor frame estimation refuses too few points") {
  const std::vector<FloorCorrespondence> three(3);
  const auto r = estimate_floor_frame(test::camera_720p(), three);
  REQUIRE_FALSE(r);
  CHECK(r.error().message.find("at least 4") != std::string::npos);
}

TEST_CASE("camera files use the key names of OpenCV's calibration sample and read back unchanged") {
  const auto path = temp_path("camera.yml");
  const auto cam = test::camera_720p();
  REQUIRE(save_camera_model(cam, path));
  cv::FileStorage fs(path, cv::FileStorage::READ);
  for (const char* key :
       {"camera_matrix", "distortion_coefficients", "avg_reprojection_error", "image_width", "image_height"})
    CHECK_MESSAGE(!fs[key].empty(), key);
  const auto back = load_camera_model(path);
  REQUIRE(back);
  CHECK(cv::norm(back->camera_matrix - cam.camera_matrix) < 1e-12);
  CHECK(back->distortion == cam.distortion);
  CHECK(back->image_size == cam.image_size);

  const auto floor_path = temp_path("floor.yml");
  REQUIRE(save_floor_frame(test::floor_frame(), floor_path));
  const auto floor = load_floor_frame(floor_path);
  REQUIRE(floor);
  CHECK(cv::norm(floor->tvec_floor_to_camera_m - test::floor_frame().tvec_floor_to_camera_m) < 1e-12);
}

TEST_CASE("a camera file without camera_matrix is an error naming the file and key") {
  const auto path = temp_path("broken.yml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_width" << 640;
  }
  const auto r = load_camera_model(path);
  REQUIRE_FALSE(r);
  CHECK(r.error().message.find(path) != std::string::npos);
  CHECK(r.error().message.find("camera_matrix") != std::string::npos);
  CHECK_FALSE(load_camera_model(temp_path("missing.yml")));
}

TEST_CASE("intrinsics from rendered chessboard views recover the camera matrix within 1 %") {
  const auto truth = test::camera_720p();
  const Renderer renderer(truth, test::floor_frame());
  const cv::Size inner(9, 6);
  const double square_m = 0.03;
  RenderOptions o;
  o.blur_sigma_px = 0.6;
  o.noise_sigma = 2.0;
  o.supersampling = 3;
  std::vector<std::vector<cv::Point2f>> views;
  int seed = 0;
  // Boards at 0.55-0.8 m, spread over a 3x3 grid of the image and tilted up to 35 degrees.
  for (const double gx : {-1.0, 0.0, 1.0})
    for (const double gy : {-1.0, 0.0, 1.0}) {
      for (const double tilt : {-0.5, 0.5}) {
        if (gx == 0.0 && gy == 0.0 && tilt > 0) continue;
        const double z = 0.55 + 0.1 * (gx + 1.0);
        const cv::Vec3d rvec(tilt * (gy == 0.0 ? 1.0 : 0.6), tilt * (gx == 0.0 ? -0.8 : 0.6), 0.1 * gx);
        cv::Matx33d r;
        cv::Rodrigues(rvec, r);
        const cv::Vec3d centre_board(4 * square_m, 2.5 * square_m, 0.0);
        const cv::Vec3d centre_cam(gx * 0.36 * z, gy * 0.23 * z, z);
        const cv::Vec3d tvec = centre_cam - r * centre_board;
        o.seed = static_cast<std::uint64_t>(++seed);
        const cv::Mat img = renderer.render_chessboard(inner.width + 1, inner.height + 1, square_m, rvec, tvec, o);
        if (auto corners = find_chessboard(img, inner)) views.push_back(*corners);
      }
    }
  MESSAGE(views.size() << " of " << seed << " views had the whole board found");
  REQUIRE(views.size() >= 12);
  const auto result = calibrate_intrinsics(views, {inner, square_m}, truth.image_size);
  REQUIRE_MESSAGE(result, (result ? "" : result.error().message));
  const auto& k = result->camera.camera_matrix;
  MESSAGE("fx " << k(0, 0) << " fy " << k(1, 1) << " cx " << k(0, 2) << " cy " << k(1, 2) << ", error "
                << result->camera.avg_reprojection_error_px << " px, coverage " << result->coverage);
  for (int i = 0; i < 2; ++i) {
    CHECK(k(i, i) == doctest::Approx(truth.camera_matrix(i, i)).epsilon(0.01));
    CHECK(k(i, 2) == doctest::Approx(truth.camera_matrix(i, 2)).epsilon(0.01));
  }
  CHECK(result->camera.avg_reprojection_error_px < 0.5);
}

TEST_CASE("calibration warns when the views miss the image's edges") {
  // Twelve views of corners all near the image centre.
  std::vector<std::vector<cv::Point2f>> views;
  for (int v = 0; v < 12; ++v) {
    const cv::Vec3d rvec(0.2 * std::sin(v), 0.2 * std::cos(v), 0.05 * v);
    std::vector<cv::Point3f> pts;
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 9; ++i)
        pts.emplace_back(0.01f * static_cast<float>(i) - 0.04f, 0.01f * static_cast<float>(j) - 0.025f, 0.0f);
    std::vector<cv::Point2f> px;
    const auto& cam = test::camera_720p();
    cv::projectPoints(pts, rvec, cv::Vec3d(0, 0, 1.0), cam.camera_matrix, cam.distortion, px);
    views.push_back(px);
  }
  // The model's origin is the first corner: a shift in the board's plane, absorbed by each view's pose.
  const auto r = calibrate_intrinsics(views, {{9, 6}, 0.01}, {1280, 720});
  REQUIRE(r);
  bool warned = false;
  for (const auto& w : r->warnings) warned |= w.find("cover") != std::string::npos;
  CHECK(warned);
}

TEST_CASE("board sizes parse as COLSxROWS") {
  CHECK(parse_board_size("9x6") == cv::Size(9, 6));
  CHECK_FALSE(parse_board_size("9x"));
  CHECK_FALSE(parse_board_size("1x6"));
  CHECK_FALSE(parse_board_size("9x6x2"));
}

TEST_CASE("the floor frame from ArUco markers laid at known floor positions puts floor points back within 2 mm") {
  const auto camera = test::camera_720p();
  const auto floor = test::floor_frame();
  // Four 0.15 m markers near the arena's corners, drawn as flat "robots" at height 0 facing +x.
  RenderOptions o;
  o.tags.height_m = 0.0;
  o.tags.aruco_size_m = 0.15;
  o.body_radius_m = 0.15;
  o.noise_sigma = 2.0;
  o.blur_sigma_px = 0.7;
  std::vector<FloorMarker> markers = {{3, {0.3, 0.3}}, {7, {2.2, 0.3}}, {11, {2.2, 1.7}}, {19, {0.3, 1.7}}};
  std::vector<RenderedRobot> drawn;
  for (const auto& m : markers) {
    drawn.push_back({static_cast<std::uint16_t>(m.id), m.centre_m.x(), m.centre_m.y(), 0.0});
    o.looks[static_cast<std::uint16_t>(m.id)].aruco_id = m.id;
  }
  const cv::Mat img = Renderer(camera, floor).render(drawn, {}, o);
  const auto pts = aruco_floor_points(img, markers, 0.15, "DICT_4X4_50");
  REQUIRE_MESSAGE(pts, (pts ? "" : pts.error().message));
  CHECK(pts->size() == 16);
  const auto est = estimate_floor_frame(camera, pts.value());
  REQUIRE(est);
  const FloorMapper truth(camera, floor);
  const FloorMapper mapper(camera, est->floor);
  double worst_m = 0.0;
  for (double x = 0.1; x <= 2.4; x += 0.2)
    for (double y = 0.1; y <= 1.9; y += 0.2) {
      const auto got = mapper.to_floor(truth.to_pixel(Vec2(x, y), 0.1), 0.1);
      REQUIRE(got);
      worst_m = std::max(worst_m, (*got - Vec2(x, y)).norm());
    }
  MESSAGE("worst floor error from ArUco markers " << worst_m * 1000.0 << " mm");
  CHECK(worst_m < 0.002);
  CHECK_FALSE(aruco_floor_points(img, markers, 0.15, "DICT_NOPE"));
}

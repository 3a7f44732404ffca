#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "jetswarm/config.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/vision/calibration.hpp"
#include "jetswarm/vision/camera.hpp"
#include "jetswarm/vision/cli.hpp"

namespace jetswarm::vision {
namespace {

int fail(const std::string& message, int code = kExitBadInput) {
  std::fprintf(stderr, "swarm-calibrate: %s\n", message.c_str());
  return code;
}

// Grabs views from a live camera: space keeps the current view when the whole board is seen.
std::vector<cv::Mat> grab_views(int index, int wanted) {
  std::vector<cv::Mat> out;
  cv::VideoCapture cap(index, cv::CAP_V4L2);
  if (!cap.isOpened()) return out;
  std::printf("camera %d: space keeps a view (%d wanted), q finishes\n", index, wanted);
  cv::Mat frame;
  while (static_cast<int>(out.size()) < wanted && cap.read(frame)) {
    cv::Mat shown = frame.clone();
    cv::putText(shown, std::to_string(out.size()) + "/" + std::to_string(wanted) + " (space: keep, q: done)", {10, 30},
                cv::FONT_HERSHEY_SIMPLEX, 0.8, {0, 255, 0}, 2);
    cv::imshow("swarm-calibrate", shown);
    const int key = cv::waitKey(10);
    if (key == 'q' || key == 27) break;
    if (key == ' ') out.push_back(frame.clone());
  }
  return out;
}

int intrinsics(const IntrinsicsArgs& a) {
  const auto board = check_intrinsics_args(a);
  if (!board) return fail(board.error().message);
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  if (a.camera >= 0) {
    images = grab_views(a.camera, a.views);
    if (images.empty()) return fail("camera " + std::to_string(a.camera) + ": no views grabbed");
    for (std::size_t i = 0; i < images.size(); ++i) names.push_back("view " + std::to_string(i + 1));
  }
  // A folder stands for its files, in name order.
  std::vector<std::string> files;
  for (const auto& p : a.images) {
    if (!std::filesystem::is_directory(p)) {
      files.push_back(p);
      continue;
    }
    std::vector<std::string> in_dir;
    for (const auto& e : std::filesystem::directory_iterator(p))
      if (e.is_regular_file()) in_dir.push_back(e.path().string());
    std::sort(in_dir.begin(), in_dir.end());
    if (in_dir.empty()) std::printf("warning: %s: an empty folder\n", p.c_str());
    files.insert(files.end(), in_dir.begin(), in_dir.end());
  }
  std::vector<std::vector<cv::Point2f>> views;
  cv::Size size;
  const std::size_t total = a.camera >= 0 ? images.size() : files.size();
  for (std::size_t i = 0; i < total; ++i) {
    cv::Mat img = a.camera >= 0 ? images[i] : cv::imread(files[i], cv::IMREAD_COLOR);
    const std::string name = a.camera >= 0 ? names[i] : files[i];
    if (img.empty()) {
      // As an image without a board is skipped: one bad file must not cost the other views.
      std::printf("[%zu/%zu] %s: warning: cannot read the image (skipped)\n", i + 1, total, name.c_str());
      std::fflush(stdout);
      continue;
    }
    if (size.area() == 0) size = img.size();
    if (img.size() != size)
      return fail(name + ": " + std::to_string(img.cols) + "x" + std::to_string(img.rows) + ", the first image is " +
                  std::to_string(size.width) + "x" + std::to_string(size.height));
    const auto corners = find_chessboard(img, *board);
    std::printf("[%zu/%zu] %s: %s\n", i + 1, total, name.c_str(),
                corners ? "board found" : "board NOT found (skipped)");
    std::fflush(stdout);
    if (corners) views.push_back(*corners);
  }
  const auto r = calibrate_intrinsics(views, {*board, a.square_m}, size);
  if (!r) return fail(r.error().message);
  const auto& k = r->camera.camera_matrix;
  std::printf("fx %.2f fy %.2f cx %.2f cy %.2f; distortion", k(0, 0), k(1, 1), k(0, 2), k(1, 2));
  for (const double d : r->camera.distortion) std::printf(" %.5f", d);
  std::printf("\navg_reprojection_error %.4f px over %zu views; image coverage %.0f %%\n",
              r->camera.avg_reprojection_error_px, views.size(), 100.0 * r->coverage);
  for (const auto& w : r->warnings) std::printf("warning: %s\n", w.c_str());
  if (const auto s = save_camera_model(r->camera, a.out); !s) return fail(s.error().message);
  std::printf("wrote %s\n", a.out.c_str());
  return kExitOk;
}

// Floor points file: [[points]] x_m, y_m, optional height_m, and u_px, v_px (where the point is in
// the image; points without them are clicked on the image in file order).
struct FloorPointSpec {
  FloorCorrespondence c;
  bool has_pixel = false;
};

std::vector<FloorPointSpec> read_points(const std::string& path) {
  const auto root = ConfigNode::parse_file(path);
  root.allow_only({"points"});
  std::vector<FloorPointSpec> out;
  for (const auto& p : root.tables("points")) {
    p.allow_only({"x_m", "y_m", "height_m", "u_px", "v_px"});
    FloorPointSpec s;
    s.c.p_floor_m = Vec2(p.number("x_m"), p.number("y_m"));
    s.c.height_m = p.non_negative("height_m", 0.0);
    s.has_pixel = p.has("u_px") || p.has("v_px");
    if (s.has_pixel) s.c.pixel = cv::Point2d(p.number("u_px"), p.number("v_px"));
    out.push_back(s);
  }
  return out;
}

void on_click(int event, int x, int y, int, void* user) {
  if (event == cv::EVENT_LBUTTONDOWN) static_cast<std::vector<cv::Point2d>*>(user)->emplace_back(x, y);
}

int floor(const FloorArgs& a) {
  if (const auto ok = check_floor_args(a); !ok) return fail(ok.error().message);
  const auto cam = load_camera_model(a.calibration);
  if (!cam) return fail(cam.error().message);
  cv::Mat image;
  if (!a.image.empty()) {
    image = cv::imread(a.image, cv::IMREAD_COLOR);
    if (image.empty()) return fail(a.image + ": cannot read the image");
  } else if (a.camera >= 0) {
    cv::VideoCapture cap(a.camera, cv::CAP_V4L2);
    if (!cap.isOpened() || !cap.read(image))
      return fail("camera " + std::to_string(a.camera) + ": cannot grab a frame");
  }
  std::vector<FloorCorrespondence> pts;
  try {
    if (!a.aruco.empty()) {
      if (image.empty()) return fail("--aruco needs --image or --camera");
      const auto root = ConfigNode::parse_file(a.aruco);
      root.allow_only({"size_m", "dictionary", "markers"});
      std::vector<FloorMarker> markers;
      for (const auto& m : root.tables("markers")) {
        m.allow_only({"id", "x_m", "y_m"});
        markers.push_back({static_cast<int>(m.integer("id")), Vec2(m.number("x_m"), m.number("y_m"))});
      }
      const auto r =
          aruco_floor_points(image, markers, root.positive("size_m"), root.string("dictionary", "DICT_4X4_50"));
      if (!r) return fail(a.aruco + ": " + r.error().message);
      pts = r.value();
      std::printf("%zu marker corners found\n", pts.size());
    } else {
      auto specs = read_points(a.points);
      std::vector<cv::Point2d> clicks;
      const bool need_clicks = std::any_of(specs.begin(), specs.end(), [](const auto& s) { return !s.has_pixel; });
      if (need_clicks) {
        if (image.empty()) return fail(a.points + ": points without u_px/v_px need --image or --camera to click on");
        cv::namedWindow("swarm-calibrate floor");
        cv::setMouseCallback("swarm-calibrate floor", on_click, &clicks);
        for (auto& s : specs) {
          if (s.has_pixel) continue;
          std::printf("click the floor point (%.3f, %.3f)\n", s.c.p_floor_m.x(), s.c.p_floor_m.y());
          std::fflush(stdout);
          const std::size_t before = clicks.size();
          while (clicks.size() == before) {
            cv::imshow("swarm-calibrate floor", image);
            if (cv::waitKey(20) == 27) return fail("cancelled", kExitFailed);
          }
          s.c.pixel = clicks.back();
          cv::drawMarker(image, s.c.pixel, {0, 0, 255}, cv::MARKER_CROSS, 20, 2);
        }
      }
      for (const auto& s : specs) pts.push_back(s.c);
    }
  } catch (const ConfigError& e) {
    return fail(e.what());
  }
  const auto est = estimate_floor_frame(cam.value(), pts);
  if (!est) return fail(est.error().message);
  const auto c = FloorMapper(cam.value(), est->floor).camera_centre_m();
  std::printf(
      "camera %.3f m above the floor at (%.3f, %.3f); reprojection %.3f px RMS; points back on the floor within "
      "%.1f mm\n",
      c[2], c[0], c[1], est->rms_reprojection_px, 1e3 * est->max_floor_error_m);
  if (est->rms_reprojection_px > 2.0)
    std::printf("warning: a reprojection error above 2 px: a point's coordinates or its click is off\n");
  if (const auto s = save_floor_frame(est->floor, a.out); !s) return fail(s.error().message);
  std::printf("wrote %s\n", a.out.c_str());
  return kExitOk;
}

}  // namespace

Result<cv::Size> check_intrinsics_args(const IntrinsicsArgs& args) {
  if (args.camera < 0 && args.images.empty())
    return Result<cv::Size>::failure("intrinsics: give chessboard images or --camera N");
  const auto board = parse_board_size(args.board);
  if (!board)
    return Result<cv::Size>::failure("--board " + args.board + ": expected COLSxROWS of inner corners, e.g. 9x6");
  if (args.square_m <= 0.0) return Result<cv::Size>::failure("--square: the side of one square in metres, > 0");
  return *board;
}

Result<> check_floor_args(const FloorArgs& args) {
  if (args.points.empty() && args.aruco.empty()) return Result<>::failure("floor: give --points or --aruco");
  return {};
}

void add_calibrate_options(CLI::App& app, CalibrateCliContext& context) {
  app.require_subcommand(1);
  app.add_option("--log-level", context.log_level, "trace, debug, info, warn, error");
}

void add_intrinsics_command(CLI::App& app, CalibrateCliContext& context) {
  auto& ia = context.intrinsics;
  auto* icmd = app.add_subcommand("intrinsics", "camera matrix and distortion from chessboard views");
  icmd->add_option("--board", ia.board, "inner corners COLSxROWS")->capture_default_str();
  icmd->add_option("--square", ia.square_m, "square side in metres")->required();
  icmd->add_option("--out", ia.out, "output file (OpenCV YAML)")->required();
  icmd->add_option("--camera", ia.camera, "grab views from this V4L2 camera instead of reading images");
  icmd->add_option("--views", ia.views, "views to grab from the camera")->capture_default_str();
  icmd->add_option("images", ia.images, "chessboard images, or folders of them (files that are no image are skipped)")
      ->check(CLI::ExistingPath);
  icmd->callback([&context] { context.action = [&context] { return intrinsics(context.intrinsics); }; });
}

void add_floor_command(CLI::App& app, CalibrateCliContext& context) {
  auto& fa = context.floor;
  auto* fcmd = app.add_subcommand("floor", "the floor's pose in the camera from known floor points or ArUco markers");
  fcmd->add_option("--calibration", fa.calibration, "camera file from 'intrinsics'")
      ->required()
      ->check(CLI::ExistingFile);
  auto* pts = fcmd->add_option("--points", fa.points, "TOML: [[points]] x_m, y_m [, height_m] [, u_px, v_px]")
                  ->check(CLI::ExistingFile);
  auto* aru = fcmd->add_option("--aruco", fa.aruco, "TOML: size_m, dictionary, [[markers]] id, x_m, y_m")
                  ->check(CLI::ExistingFile);
  pts->excludes(aru);
  fcmd->add_option("--image", fa.image, "an image from the mounted camera")->check(CLI::ExistingFile);
  fcmd->add_option("--camera", fa.camera, "grab the image from this V4L2 camera");
  fcmd->add_option("--out", fa.out, "output file (OpenCV YAML)")->required();
  fcmd->callback([&context] { context.action = [&context] { return floor(context.floor); }; });
}

int run_calibrate(CalibrateCliContext& context) {
  if (!setup_logging("swarm-calibrate", context.log_level)) return fail("unknown --log-level " + context.log_level);
  if (!context.action) return fail("no command given (try --help)");
  return context.action();
}

}  // namespace jetswarm::vision
